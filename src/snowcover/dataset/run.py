"""Making a whole set: in this process, in worker processes, or as Ray tasks.

Samples already made (their folder complete) are skipped, so an interrupted run is
finished by running it again, and a spec that differs from the set's only in ``count``
grows it (a sample does not depend on the count); stale temporary folders of a killed
worker are removed first. The index (``index.jsonl``) and the COCO annotations
(``annotations.json``) are written at the end from every sample's record, in index
order, so they are the same whichever way and in whatever order the samples were made;
a run stopped by Ctrl-C, SIGTERM or a dead worker writes them too, for what is made, once
its worker processes are ended (not waited for). ``run.json`` holds what is not part of
the set: how long it took, and where the time went.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

from .. import parallel
from ..errors import OutputError, ParamError, WorkerError
from ..outputs import atomic_path
from .sample import SAMPLES, LAYOUT, Worker, folder_name
from .spec import Spec

#: Files of the set itself, beside the samples folder.
INDEX, COCO, SPEC_COPY, RUN_REPORT = "index.jsonl", "annotations.json", "spec.json", "run.json"
#: The COCO category of the snow masks.
SNOW_CATEGORY = {"id": 1, "name": "snow", "supercategory": "weather"}


# --- the set ------------------------------------------------------------------------------------
def done(spec: Spec, index: int) -> bool:
    return (Path(spec.out) / SAMPLES / folder_name(index) / "record.json").is_file()


def _spec_record(spec: Spec) -> dict:
    """What spec.json holds: the spec as JSON values, without its own path and the out folder."""
    return json.loads(json.dumps({k: v for k, v in spec.to_dict().items() if k not in ("spec", "out")}))


def _differences(stored: dict, mine: dict) -> list:
    """The keys (``snow.ring_radius`` inside a table) whose values differ, count aside, as
    "key (the set's: a, this spec's: b)"."""
    out = []
    for key in sorted(set(stored) | set(mine)):
        a, b = stored.get(key), mine.get(key)
        if key == "count" or a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            out += [f"{key}.{k} (the set's: {json.dumps(a.get(k))}, this spec's: {json.dumps(b.get(k))})"
                    for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
        else:
            out.append(f"{key} (the set's: {json.dumps(a)}, this spec's: {json.dumps(b)})")
    return out


def _prepare(spec: Spec):
    """Make the set's folder (or check that one from the same spec is there, or from one
    that differs only in a larger count: the set grows) and remove temporary folders that
    a killed worker left."""
    out = Path(spec.out)
    if out.exists() and not out.is_dir():
        raise OutputError(out, "exists and is not a folder")
    mine, stored = _spec_record(spec), None
    copy = out / SPEC_COPY
    if copy.is_file():
        try:
            stored = json.loads(copy.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as e:
            raise OutputError(copy, f"is not the JSON a data set's {SPEC_COPY} holds ({e}); remove the folder "
                                    "or give another out folder") from None
        differs = _differences(stored, mine) if isinstance(stored, dict) else [SPEC_COPY]
        if differs:
            raise OutputError(out, f"holds a set made from another spec: {'; '.join(differs)} differ (see its "
                                   f"{SPEC_COPY}; only count may change, to grow the set): give another out "
                                   "folder, or remove this one")
        if mine["count"] < stored.get("count", 0):
            raise OutputError(out, f"holds a set of count = {stored['count']}, and this spec has count = "
                                   f"{mine['count']}: a set grows but does not shrink (give count >= "
                                   f"{stored['count']}, or --samples to make some again elsewhere)")
    (out / SAMPLES).mkdir(parents=True, exist_ok=True)
    if stored is None or mine["count"] != stored.get("count"):
        with atomic_path(copy) as tmp:
            tmp.write_text(json.dumps(mine, indent=1, sort_keys=True))
    for stale in (out / SAMPLES).glob(".*.tmp"):
        shutil.rmtree(stale, ignore_errors=True)


def run(spec: Spec, workers: int = 1, ray_address: str | None = None, use_ray: bool = False,
        samples=None, progress: bool | None = None) -> dict:
    """Make every sample of ``spec`` not made yet (or only ``samples``, indices), with
    ``workers`` processes (1: this one), or as Ray tasks (``use_ray``; ``ray_address`` None
    starts a local Ray, or 'auto' / 'ray://host:10001' joins a cluster, ``workers`` actors).
    Then write the index and the COCO annotations. Returns the summary (also in run.json)."""
    from ..progress import bar

    if workers < 1:
        raise ParamError(f"--workers must be at least 1, not {workers}")
    wanted = range(spec.count) if samples is None else sorted(set(samples))
    for i in wanted:
        if not 0 <= i < spec.count:
            raise ParamError(f"sample {i} is out of range [0, {spec.count - 1}]")
    # samples of one scene (or photo) one after another: a worker then keeps it on its GPU
    todo = sorted((i for i in wanted if not done(spec, i)), key=lambda i: (i % len(spec.sources), i))
    joined = parallel.join_ray(ray_address) if use_ray and todo else False  # before anything is written
    try:
        _prepare(spec)
        t0 = time.perf_counter()
        results = []
        steps = bar(len(todo), "samples", "sample", progress)
        making = _execute(spec, todo, workers, use_ray, ray_address)
        try:
            for result in making:
                results.append(result)
                steps.update()
        except BaseException:  # Ctrl-C, SIGTERM, a dead worker: the index of what is made
            making.close()  # the workers ended and their temporary folders removed first
            write_index(spec, _failed(results))
            raise
        finally:
            steps.close()
    finally:
        if joined:
            import ray

            ray.shutdown()
    elapsed = time.perf_counter() - t0
    failed = [r["record"] for r in results if r["record"]["status"] == "failed"]
    records = write_index(spec, _failed(results))
    stages = {}
    for r in results:
        for k, v in r["seconds"].items():
            stages[k] = stages.get(k, 0.0) + v
    made = len(results) - len(failed)
    summary = {"made": made, "skipped": len(wanted) - len(todo), "failed": len(failed),
               "in_set": sum(r["status"] == "done" for r in records), "count": spec.count,
               "seconds": elapsed, "samples_per_second": made / elapsed if elapsed > 0 and made else 0.0,
               "stage_seconds": stages, "workers": workers, "ray": use_ray,
               "errors": sorted({f["error"] for f in failed}),
               "lidar_empty": [r["index"] for r in records if r.get("status") == "done"
                               and r.get("lidar", {}).get("points", 1) == 0]}
    with atomic_path(Path(spec.out) / RUN_REPORT) as tmp:
        tmp.write_text(json.dumps(summary, indent=1))
    return summary


def _failed(results: list) -> dict:
    """index -> error of the samples among ``results`` that failed."""
    return {r["record"]["index"]: r["record"]["error"] for r in results if r["record"]["status"] == "failed"}


def _execute(spec: Spec, todo: list, workers: int, use_ray: bool, address):
    """Yield each sample's result as it is made: here with the next sample read while one
    is written (``Worker.submit``), else in processes or on Ray (``parallel.execute``)."""
    if not todo:
        return
    if workers == 1 and not use_ray:
        worker = Worker(spec)
        try:
            waiting = None
            for i in todo:
                nxt = worker.submit(i)
                if waiting is not None:
                    yield waiting.result()
                waiting = nxt
            yield waiting.result()
        finally:
            worker.close()
        return
    try:
        yield from parallel.execute(Worker, (spec,), todo, workers, use_ray, "sample")
    except WorkerError as e:
        raise WorkerError(f"{e}: run the same command again to finish the set (what is made is kept)") from e
    finally:
        for stale in (Path(spec.out) / SAMPLES).glob(".*.tmp"):  # a dead worker's half-written sample
            shutil.rmtree(stale, ignore_errors=True)


def write_index(spec: Spec, failed: dict | None = None) -> list:
    """index.jsonl (one record a sample, index order: "done", "failed" with its error
    (``failed``: index -> error, from this run) or "missing") and annotations.json (COCO:
    the snow mask of every made sample, RLE). Returns the records."""
    failed = failed or {}
    out = Path(spec.out)
    records = []
    for i in range(spec.count):
        name = folder_name(i)
        path = out / SAMPLES / name / "record.json"
        if path.is_file():
            records.append(json.loads(path.read_text()))
        else:
            scene = spec.scene_name(spec.sources[i % len(spec.sources)])
            records.append({"index": i, "folder": f"{SAMPLES}/{name}", "scene": scene, "status": "missing"})
    lines = []
    for r in records:
        entry = {k: r[k] for k in ("index", "folder", "scene", "status")}
        if r["status"] == "done":
            entry.update(seed=r["snow"]["seed"], coverage_mean=r["coverage_mean"])
        elif r["index"] in failed:
            entry.update(status="failed", error=failed[r["index"]])
        lines.append(json.dumps(entry, sort_keys=True))
    with atomic_path(out / INDEX) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    images, annotations = [], []
    for r in records:
        if r["status"] != "done":
            continue
        image_id = r["index"] + 1
        images.append({"id": image_id, "file_name": f"{r['folder']}/snowy.png",
                       "width": r["camera"]["width"], "height": r["camera"]["height"]})
        annotations.append({"id": image_id, "image_id": image_id, "category_id": SNOW_CATEGORY["id"],
                            "iscrowd": 0, **r["coco"]})
    coco = {"info": {"description": "snowcover data set", "version": "1.0"},
            "images": images, "annotations": annotations, "categories": [SNOW_CATEGORY]}
    with atomic_path(out / COCO) as tmp:
        tmp.write_text(json.dumps(coco))
    return records


def describe_layout() -> str:
    return "\n".join(f"{name}: {what}" for name, what in LAYOUT.items())
