// Validate glTF binaries with the Khronos validator: node gltf_validate.mjs FILE.glb ...
// Prints one JSON line per file: its name and the validator's issue counts and messages.
import { createRequire } from "module";
import { readFileSync } from "fs";

const require = createRequire(process.env.GLTF_VALIDATOR_MODULES + "/");
const validator = require("gltf-validator");

for (const file of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(readFileSync(file)), { maxIssues: 50 });
  const messages = report.issues.messages.filter((m) => m.severity <= 1)
    .map((m) => `${m.severity === 0 ? "error" : "warning"} ${m.code}: ${m.message} (${m.pointer || ""})`);
  console.log(JSON.stringify({ file, errors: report.issues.numErrors, warnings: report.issues.numWarnings, messages }));
}
