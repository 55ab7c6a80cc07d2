"""Field geometry presets (field frame: origin at the centre spot, x to the opponent goal).

`spl2011` is the report's field (docs/log-format.md); `spl2020` is today's larger one.
Shared by the simulator and the renderers; the behaviour keeps its own report constants.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FieldGeometry:
    name: str
    length_mm: float          # between the goal lines
    width_mm: float           # between the touch lines
    goal_post_y_mm: float     # posts at y = +-this, on x = +-length/2
    post_radius_mm: float
    goal_depth_mm: float
    box_depth_mm: float       # goal box, measured from the goal line
    box_width_mm: float
    penalty_spot_mm: float    # from the goal line
    centre_circle_radius_mm: float
    ball_radius_mm: float
    ball_mass_kg: float
    border_mm: float          # walls this far outside the lines

    @property
    def goal_x_mm(self) -> float:
        """Our goal line (x < 0)."""
        return -self.length_mm / 2

    def lines(self) -> list[list[tuple[float, float]]]:
        """Polylines of the field markings, goals and box (for drawing)."""
        hl, hw = self.length_mm / 2, self.width_mm / 2
        bd, bw = self.box_depth_mm, self.box_width_mm / 2
        gy, gd = self.goal_post_y_mm, self.goal_depth_mm
        out = [
            [(-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw), (-hl, -hw)],
            [(0.0, -hw), (0.0, hw)],
        ]
        for s in (-1.0, 1.0):
            x = s * hl
            out.append([(x, -bw), (x - s * bd, -bw), (x - s * bd, bw), (x, bw)])
            out.append([(x, -gy), (x + s * gd, -gy), (x + s * gd, gy), (x, gy)])
        import math
        n = 48
        r = self.centre_circle_radius_mm
        out.append([(r * math.cos(2 * math.pi * i / n), r * math.sin(2 * math.pi * i / n)) for i in range(n + 1)])
        return out


SPL2011 = FieldGeometry("spl2011", 6000.0, 4000.0, 700.0, 50.0, 500.0, 600.0, 2200.0, 1800.0,
                        600.0, 32.5, 0.055, 400.0)
SPL2020 = FieldGeometry("spl2020", 9000.0, 6000.0, 750.0, 50.0, 500.0, 600.0, 2200.0, 1300.0,
                        750.0, 50.0, 0.044, 700.0)
FIELDS = {f.name: f for f in (SPL2011, SPL2020)}
