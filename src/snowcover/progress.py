"""Progress bars (tqdm) that stay quiet in logs.

A bar is drawn on stderr only when stderr is a terminal, so a CI log or a file that
stderr is sent to holds no rows of carriage-return updates; ``enabled`` forces it on or off.
"""

from __future__ import annotations


def bar(total: int, desc: str, unit: str, enabled: bool | None = None):
    """A tqdm bar over ``total`` steps. enabled: None draws it only on a terminal."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, disable=None if enabled is None else not enabled,
                dynamic_ncols=True)


def plural(n: int, word: str, words: str | None = None) -> str:
    """'1 mesh', '2 meshes', '0 triangles'."""
    return f"{n:,} {word if n == 1 else (words or word + 's')}"
