"""The paper's three conditions per task (E¹, E², E³) and their labels; see ``protocol.py`` for what each changes."""

from __future__ import annotations

from dataclasses import dataclass

from wmlabel.errors import InputError
from wmtrain.evaluate.success import TASKS

# task → (condition values, unit, label format)
CONDITIONS: dict[str, tuple[tuple[float, ...], str, str]] = {
    "sit": ((0.20, 0.25, 0.30), "m", "chair {:.2f} m"),
    "lie": ((0.0, 45.0, 90.0), "deg", "bed {:g}°"),
    "lean-shoulder": ((0.1, 0.2, 0.3), "m", "leg raised {:.1f} m"),
    "lean-elbow": ((0.1, 0.2, 0.3), "m", "leg raised {:.1f} m"),
}


@dataclass
class Condition:
    task: str
    index: int  # 0, 1, 2 → E¹, E², E³
    value: float
    unit: str

    @property
    def label(self) -> str:
        return CONDITIONS[self.task][2].format(self.value)


def conditions(task: str) -> list[Condition]:
    if task not in CONDITIONS:
        raise InputError(f"unknown task '{task}' (known: {', '.join(TASKS)})")
    values, unit, _ = CONDITIONS[task]
    return [Condition(task, i, v, unit) for i, v in enumerate(values)]
