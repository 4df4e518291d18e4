"""Where each file of a CableSort dataset folder lives (the one place that knows the layout).

```
DIR/images/<seed>.png   RGB image
DIR/annotations.json    COCO instances of every finished seed
DIR/gt/<seed>.json      calibration and structure ground truth (written last: marks a seed done)
DIR/parts/<seed>.json   the seed's COCO part (annotations.json is rebuilt from these)
DIR/failed/<seed>.json  a seed that could not be made, with the reason
```
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["DatasetDir"]


@dataclass(frozen=True)
class DatasetDir:
    """A dataset folder's paths.

    Attributes:
        root: The folder.
    """

    root: Path

    SUBDIRS = ("images", "parts", "gt", "failed")

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root))

    @property
    def annotations(self) -> Path:
        """``annotations.json``."""
        return self.root / "annotations.json"

    def image(self, seed: int | str) -> Path:
        """The RGB image of ``seed``."""
        return self.root / "images" / f"{seed}.png"

    def gt(self, seed: int | str) -> Path:
        """The ground truth (and calibration) of ``seed``."""
        return self.root / "gt" / f"{seed}.json"

    def part(self, seed: int | str) -> Path:
        """The COCO part of ``seed``."""
        return self.root / "parts" / f"{seed}.json"

    def failed(self, seed: int | str) -> Path:
        """Why ``seed`` could not be made."""
        return self.root / "failed" / f"{seed}.json"

    def has_gt(self) -> bool:
        """Does the folder hold ground truth (a CableSort dataset, not only COCO images)?"""
        return (self.root / "gt").is_dir()

    def finished(self) -> list[int]:
        """Seeds with ground truth (finished), ascending."""
        return sorted(int(p.stem) for p in (self.root / "gt").glob("*.json"))

    def parts(self) -> list[Path]:
        """Every part file, by seed."""
        return sorted((self.root / "parts").glob("*.json"), key=lambda p: int(p.stem))
