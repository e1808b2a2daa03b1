"""Adhesion along the track: segments of the line where the grip differs from the vehicle's own values.

```yaml
track:                                     # positions along the track [m], x = 0 where the leading axle starts
  - {from: 150.0, to: 230.0, preset: wet}
  - {from: 300.0, to: 320.0, factor: 0.5}  # scales the axle's own T0 and T01 (v0s unchanged)
  - {from: 400.0, to: 410.0, adhesion_force: 5000.0, sliding_force: 3000.0, friction_decay_velocity: 5.0}
```

Segments are half-open, [from, to): a wheel at exactly `from` is on the segment, at exactly `to` it has left
it.  Where no segment lies, the axle keeps its own values (`ModelParams`: T0, T01, v0s).  A segment gives
its grip in one of three ways, exactly one per segment:

* `preset`: a named condition, T0 = mu0*Q, T01 = A*T0, v0s = 1/B for the axle's wheel load Q (Polach's form,
  see `params.adhesion_preset`): `paper`, `dry`, `wet` (Polach 2005, Table 2) and the low-adhesion
  conditions `leaves` and `oil` below;
* `factor`: T0 and T01 of the axle scaled by the factor (> 0; above 1 for sanded rail), v0s unchanged;
* explicit `adhesion_force` and `sliding_force` [N] (T01 <= T0), `friction_decay_velocity` [m/s] optional
  (default: the axle's own v0s).

Low-adhesion presets: what is published and what is assumed
-------------------------------------------------------------
Published adhesion levels (the friction coefficient at the adhesion limit, mu0 = T0/Q):

* clean dry rail 0.20-0.40, wet rail 0.10-0.20, and moist crushed leaves "as low as 0.01"; a full-service brake
  of 9 %g needs about 0.09 and starting a multiple unit about 0.15 (Rail-Traction, "What is low adhesion",
  https://www.rail-traction.com/what-is-low-adhesion/, after the GB adhesion management guidance);
* an elm-leaf film lowers the pin-on-disc friction coefficient by a factor of four against the clean contact,
  and a rail lubricant lowers it further (Olofsson & Sundvall 2004);
* oil on the railhead lowers adhesion markedly below dry and water contamination, the lowest with oil and
  water mixed (Wang et al. 2011, JD-1 roller rig); with oil the adhesion coefficient hardly depends on speed,
  temperature or roughness (Zhu et al. 2012, mini-traction machine);
* the review of low-adhesion research for RSSB (Fulford 2004) collects these mechanisms for the GB network.

Assumed here (railgrip's choice, not a fit to any one measurement):

* `leaves`: mu0 = 0.05, inside the published leaf-film range (0.01 at worst, a quarter of clean friction
  in Olofsson & Sundvall's tests) and below the 0.09 a service brake needs;
* `oil`: mu0 = 0.08, below wet rail and above the worst leaf films, as the oil tests above order them;
  we did not take a figure from their tables, so treat it as a value of the right order;
* for both, Polach's A = 0.4 and B = 0.2 s/m of the `wet` set: no published Polach fit of A and B for leaf
  or oil films is known to us.  In railgrip's model the results do not depend on v0s = 1/B at all and depend
  on A only through T01 = A*T0 (docs/model.md, "How results depend on v0s").

References
----------
Lewandowski et al. 2022, eq. (5b) (phi with T0, T01, v0s).
Polach, O., Creep forces in simulations of traction vehicles running on adhesion limit, Wear 258 (2005)
992-1000, Table 2.
Olofsson, U., Sundvall, K., Influence of leaf, humidity and applied lubrication on friction in the wheel-rail
contact: pin-on-disc experiments, Proc. IMechE Part F 218 (2004) 235-242, doi:10.1243/0954409042389364.
Wang, W.J., Zhang, H.F., Wang, H.Y., Liu, Q.Y., Zhu, M.H., Study on the adhesion behavior of wheel/rail under
oil, water and sanding conditions, Wear 271 (2011) 2693-2698.
Zhu, Y., Olofsson, U., Persson, K., Investigation of factors influencing wheel-rail adhesion using a
mini-traction machine, Wear 292 (2012) 218-231, doi:10.1016/j.wear.2012.05.006.
Fulford, C.R., Review of low adhesion research, RSSB report T354 (2004).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any, Mapping

from ..errors import ParameterError, ScenarioError
from .params import ADHESION_PRESETS, ModelParams, adhesion_preset, polach_adhesion
from .parsing import as_float, checked_mapping

# Low-adhesion conditions as Polach sets (mu0, A, B [s/m]); the choice and its sources: module docstring.
LOW_ADHESION_SETS: dict[str, tuple[float, float, float]] = {
    "leaves": (0.05, 0.4, 0.2),
    "oil": (0.08, 0.4, 0.2),
}
TRACK_PRESETS: tuple[str, ...] = (*ADHESION_PRESETS, *LOW_ADHESION_SETS)

_EXPLICIT = ("adhesion_force", "sliding_force", "friction_decay_velocity")
_KEYS = ("from", "to", "preset", "factor", *_EXPLICIT)

Grip = tuple[float, float, float]  #: (T0 [N], T01 [N], v0s [m/s])


def track_preset(name: str, wheel_load: float) -> Grip:
    """(T0 [N], T01 [N], v0s [m/s]) of a track preset for a wheel load Q [N]."""
    if name in LOW_ADHESION_SETS:
        values = polach_adhesion(*LOW_ADHESION_SETS[name], wheel_load)
    else:
        values = adhesion_preset(name, wheel_load)
    return values["adhesion_force"], values["sliding_force"], values["friction_decay_velocity"]


@dataclass(frozen=True)
class Segment:
    """One stretch [start, end) of the track [m] and how it sets the grip."""

    start: float  #: [m]
    end: float  #: [m], may be inf
    preset: str | None = None
    factor: float | None = None
    explicit: tuple[float, float, float | None] | None = None  #: (T0 [N], T01 [N], v0s [m/s] or None)

    def grip(self, base: ModelParams) -> Grip:
        if self.preset is not None:
            return track_preset(self.preset, base.wheel_load)
        if self.factor is not None:
            return self.factor * base.adhesion_force, self.factor * base.sliding_force, base.friction_decay_velocity
        t0, t01, v0s = self.explicit  # type: ignore[misc]
        return t0, t01, base.friction_decay_velocity if v0s is None else v0s

    def as_dict(self) -> dict[str, Any]:
        row: dict[str, Any] = {"from": self.start, "to": self.end}
        if self.preset is not None:
            row["preset"] = self.preset
        elif self.factor is not None:
            row["factor"] = self.factor
        else:
            t0, t01, v0s = self.explicit  # type: ignore[misc]
            row.update(adhesion_force=t0, sliding_force=t01)
            if v0s is not None:
                row["friction_decay_velocity"] = v0s
        return row


class Track:
    """Segments of the track, sorted and not overlapping, with lookups by position (bisect, O(log n)).

    Positions are track coordinates [m] with x = 0 where the leading axle starts; an axle `position` p [m]
    behind the leading axle is at x(t) - p, so it starts at -p and meets every segment p metres later.
    """

    def __init__(self, segments: list[Segment] | tuple[Segment, ...] = ()):
        self.segments: tuple[Segment, ...] = tuple(sorted(segments, key=lambda s: s.start))
        self._starts = [s.start for s in self.segments]
        self._edges = sorted({e for s in self.segments for e in (s.start, s.end)})

    @classmethod
    def from_list(cls, rows: Any, source: str) -> "Track":
        """The scenario key `track:` (a list of segments; None or empty: no segments).  Bad rows are a
        ScenarioError naming `track[i].<field>`."""
        if rows is None:
            return cls()
        if not isinstance(rows, list):
            raise ScenarioError(source, "track", f"must be a list of segments {{from, to, preset|factor|adhesion_force...}}, got {rows!r}")
        segments = [_segment(row, f"track[{i}]", source) for i, row in enumerate(rows)]
        order = sorted(range(len(segments)), key=lambda i: segments[i].start)
        for a, b in zip(order, order[1:]):
            if segments[b].start < segments[a].end:
                raise ScenarioError(source, f"track[{b}]",
                                    f"overlaps track[{a}]: [{segments[b].start!r}, {segments[b].end!r}) starts before "
                                    f"[{segments[a].start!r}, {segments[a].end!r}) ends")
        return cls(segments)

    @property
    def empty(self) -> bool:
        return not self.segments

    def segment_at(self, x: float) -> Segment | None:
        """The segment under track position x [m], or None."""
        i = bisect.bisect_right(self._starts, x) - 1
        if i >= 0 and x < self.segments[i].end:
            return self.segments[i]
        return None

    def grip(self, x: float, base: ModelParams) -> Grip:
        """(T0 [N], T01 [N], v0s [m/s]) under a wheel at track position x [m]; the axle's own `base` values
        where no segment lies.  Presets use base.wheel_load, the static Q: load transfer (T0_i = T0*Q_i/Q)
        is the caller's to apply on top, the same for every kind of segment."""
        segment = self.segment_at(x)
        if segment is None:
            return base.adhesion_force, base.sliding_force, base.friction_decay_velocity
        return segment.grip(base)

    def next_boundary(self, x: float) -> float:
        """The smallest segment edge strictly greater than x [m] (math.inf if none): where the grip under a
        wheel at x can next change, so a step can be split exactly there."""
        i = bisect.bisect_right(self._edges, x)
        return self._edges[i] if i < len(self._edges) else math.inf

    def as_list(self) -> list[dict[str, Any]]:
        """The segments as plain rows (sorted by `from`), for provenance; `Track.from_list` reads them back."""
        return [s.as_dict() for s in self.segments]


def _number(row: Mapping[str, Any], key: str, where: str, source: str) -> float:
    try:
        return as_float(f"{where}.{key}", row[key])
    except ParameterError:
        raise ScenarioError(source, f"{where}.{key}", f"must be a number, got {row[key]!r}") from None


def _segment(row: Any, where: str, source: str) -> Segment:
    checked_mapping(row, where, _KEYS, source)
    for key in ("from", "to"):
        if key not in row:
            raise ScenarioError(source, f"{where}.{key}", "is missing")
    start, end = _number(row, "from", where, source), _number(row, "to", where, source)
    if not math.isfinite(start) or start < 0.0:
        raise ScenarioError(source, f"{where}.from", f"must be a finite position >= 0 [m], got {row['from']!r}")
    if math.isnan(end) or end < 0.0:
        raise ScenarioError(source, f"{where}.to", f"must be a position >= 0 [m], got {row['to']!r}")
    if start >= end:
        raise ScenarioError(source, where, f"`from` must be less than `to`, got from {start!r} >= to {end!r}")

    ways = [k for k in ("preset", "factor") if k in row] + (["explicit"] if any(k in row for k in _EXPLICIT) else [])
    if len(ways) != 1:
        described = " and ".join("adhesion_force/sliding_force" if w == "explicit" else w for w in ways)
        reason = f"gives both {described}" if ways else "gives no grip"
        raise ScenarioError(source, where, f"{reason}: give exactly one of preset, factor or adhesion_force/sliding_force")

    if "preset" in row:
        name = row["preset"]
        if name not in TRACK_PRESETS:
            raise ScenarioError(source, f"{where}.preset", f"is not a preset (known: {', '.join(TRACK_PRESETS)}), got {name!r}")
        return Segment(start, end, preset=str(name))
    if "factor" in row:
        factor = _number(row, "factor", where, source)
        if not math.isfinite(factor) or factor <= 0.0:
            raise ScenarioError(source, f"{where}.factor", f"must be a finite number > 0, got {row['factor']!r}")
        return Segment(start, end, factor=factor)
    return Segment(start, end, explicit=_explicit(row, where, source))


def _explicit(row: Mapping[str, Any], where: str, source: str) -> tuple[float, float, float | None]:
    for key in ("adhesion_force", "sliding_force"):
        if key not in row:
            raise ScenarioError(source, f"{where}.{key}", "is missing (explicit grip needs adhesion_force and sliding_force)")
    t0 = _number(row, "adhesion_force", where, source)
    t01 = _number(row, "sliding_force", where, source)
    v0s = _number(row, "friction_decay_velocity", where, source) if "friction_decay_velocity" in row else None
    if not math.isfinite(t0) or t0 <= 0.0:
        raise ScenarioError(source, f"{where}.adhesion_force", f"must be a finite force > 0 [N], got {row['adhesion_force']!r}")
    if not math.isfinite(t01) or t01 < 0.0:
        raise ScenarioError(source, f"{where}.sliding_force", f"must be a finite force >= 0 [N], got {row['sliding_force']!r}")
    if t01 > t0:
        raise ScenarioError(source, f"{where}.sliding_force", f"must not exceed adhesion_force ({t0!r}), got {t01!r}")
    if v0s is not None and (not math.isfinite(v0s) or v0s <= 0.0):
        raise ScenarioError(source, f"{where}.friction_decay_velocity",
                            f"must be a finite velocity > 0 [m/s], got {row['friction_decay_velocity']!r}")
    return t0, t01, v0s
