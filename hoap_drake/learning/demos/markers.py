"""The thesis' 21-marker set (fig. 3.10) and the table mapping it to the labels in a C3D file.

Markers (bilateral except C7): first and fifth metatarsal heads, lateral malleolus (ankle),
lateral femoral epicondyle (knee), greater trochanter (hip), anterior and posterior superior
iliac spines, seventh cervical vertebra, acromion (shoulder), lateral humeral epicondyle
(elbow), styloid process (wrist).

Canonical names are ``R_*`` / ``L_*`` (below); ``DEFAULT_LABELS`` gives the labels our
synthetic files use (in the style of fig. 3.10: ``R1MT``, ``RANK``...). A lab whose files use
other labels passes its own table (``MarkerMap.from_mapping`` / ``MarkerMap.from_json``: a JSON
object ``{"R_ANKLE": "RLM", ...}``; canonical names left out keep their default label). The
loader also reads ``markers.json`` from a demonstrations folder if present.

``REQUIRED`` are the markers the 3-link fit and the foot need (both sides): ankle, knee,
greater trochanter, acromion, first metatarsal head. The others are read when present.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Mapping

from hoap_drake.errors import ConfigError

__all__ = [
    "MARKERS",
    "MARKER_DESCRIPTIONS",
    "DEFAULT_LABELS",
    "REQUIRED",
    "MarkerMap",
    "FOOT_HEEL_RATIO",
    "FOOT_TOE_RATIO",
    "MID_CHEST_FRACTION",
]

_SITES = (
    ("MT1", "first metatarsal head"),
    ("MT5", "fifth metatarsal head"),
    ("ANKLE", "lateral malleolus"),
    ("KNEE", "lateral femoral epicondyle"),
    ("HIP", "greater trochanter"),
    ("ASIS", "anterior superior iliac spine"),
    ("PSIS", "posterior superior iliac spine"),
    ("SHOULDER", "acromion process"),
    ("ELBOW", "lateral humeral epicondyle"),
    ("WRIST", "styloid process"),
)
_SHORT = {"MT1": "1MT", "MT5": "5MT", "ANKLE": "ANK", "KNEE": "KNE", "HIP": "GT",
          "ASIS": "ASIS", "PSIS": "PSIS", "SHOULDER": "SHO", "ELBOW": "ELB", "WRIST": "WRI"}

MARKER_DESCRIPTIONS: dict[str, str] = {}
DEFAULT_LABELS: dict[str, str] = {}
for _site, _desc in _SITES:
    for _side, _word in (("R", "right"), ("L", "left")):
        MARKER_DESCRIPTIONS[f"{_side}_{_site}"] = f"{_word} {_desc}"
        DEFAULT_LABELS[f"{_side}_{_site}"] = f"{_side}{_SHORT[_site]}"
MARKER_DESCRIPTIONS["C7"] = "seventh cervical vertebra"
DEFAULT_LABELS["C7"] = "C7"

#: The 21 canonical marker names.
MARKERS: tuple[str, ...] = tuple(DEFAULT_LABELS)
assert len(MARKERS) == 21

#: Markers the 3-link fit and the foot need.
REQUIRED: tuple[str, ...] = tuple(
    f"{side}_{site}" for site in ("ANKLE", "KNEE", "HIP", "SHOULDER", "MT1") for side in "RL"
)

#: Foot proportions used to place the heel and the toe tip from the markers (no heel marker in
#: the set): with ``d`` the ankle-to-first-metatarsal distance along the foot, the heel lies
#: ``FOOT_HEEL_RATIO d`` behind the malleolus and the toe tip ``FOOT_TOE_RATIO d`` ahead of the
#: metatarsal head. From average foot anthropometry: malleolus at about 23 % and first
#: metatarsal head at about 72 % of the foot length from the heel (so 0.23 / 0.49, 0.28 / 0.49).
FOOT_HEEL_RATIO = 0.23 / 0.49
FOOT_TOE_RATIO = 0.28 / 0.49

#: "Hip - middle of the chest" (thesis 3.4.1): the chest's middle taken this fraction of the way
#: from the hip (greater trochanter) to the shoulder (acromion); the upper body's centre of
#: mass lies at about 0.63 of that distance (Winter), where link 3's point mass belongs.
MID_CHEST_FRACTION = 0.65


@dataclasses.dataclass(frozen=True)
class MarkerMap:
    """Canonical marker name -> label in the C3D file."""

    labels: Mapping[str, str] = dataclasses.field(default_factory=lambda: dict(DEFAULT_LABELS))

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, str], where: str = "marker map") -> "MarkerMap":
        """Defaults overridden by ``mapping``; unknown canonical names raise ``ConfigError``."""
        if not isinstance(mapping, Mapping):
            raise ConfigError(f"{where}: expected an object of canonical name -> file label")
        unknown = sorted(set(mapping) - set(MARKERS))
        if unknown:
            raise ConfigError(
                f"{where}: unknown marker name(s) {', '.join(unknown)}; the canonical names are "
                f"{', '.join(MARKERS)}"
            )
        labels = dict(DEFAULT_LABELS)
        for key, value in mapping.items():
            if not isinstance(value, str) or not value.strip():
                raise ConfigError(f"{where}: the label of {key} must be a non-empty string")
            labels[key] = value.strip()
        if len(set(labels.values())) != len(labels):
            raise ConfigError(f"{where}: two markers map to the same file label")
        return cls(labels)

    @classmethod
    def from_json(cls, path: str | Path) -> "MarkerMap":
        """Read a JSON marker table (see the module docstring)."""
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ConfigError(f"{path}: marker table not found") from None
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{path}, line {exc.lineno}: not valid JSON ({exc.msg})") from None
        return cls.from_mapping(data, where=str(path))

    def label(self, name: str) -> str:
        return self.labels[name]
