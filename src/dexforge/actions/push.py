"""push: slide a free object along the table to the destination without lifting it.

(Pushing an articulated part shut is ``close``: the decomposer maps "push the drawer" there.) The tuned prior
is a fingertip sweep (:class:`~dexforge.control.primitives.Sweep`: palm down, fingers toward the destination,
fingertips behind the object at ``TIP_HEIGHT`` of its height, then straight to the destination); the generic
prior translates the palm by the object's offset to the destination without lifting (from a pre-grasp above
the object it passes over it). The ``height`` term penalises any rise.
"""

from __future__ import annotations

from dexforge.actions._carry import CarryAction
from dexforge.actions.base import StepContext, register
from dexforge.actions.goals import dest_point, object_box
from dexforge.control import primitives as P

GAP = 0.03
"""Metres between the fingertips and the object's back before the push."""
TIP_HEIGHT = 0.6
"""Fingertip height as a fraction of the object's height during the push."""
SWEEP_STEPS = 180
"""Control steps of the sweep (above the behind point, down, push)."""
RIM_GAP = 0.01
"""Metres the tuned prior stops the object short of touching the destination's footprint."""


def dest_reach(f) -> float:
    """Half the destination's larger footprint extent (m): "push the car to the bowl" is measured from the
    bowl's rim, not its centre (an object pushed along the table cannot enter a bowl or climb a plate)."""
    return 0.5 * max(f.dest_size[0], f.dest_size[1]) if (f.dest is not None and f.dest_size) else 0.0


def _rim_point(box_fn, dest_fn, f):
    """``sim -> [N, 3]``: where the object's centre should stop: short of the destination's footprint."""
    import numpy as np

    reach = dest_reach(f)
    half = 0.5 * max(f.object_size[0], f.object_size[1]) if f.object_size else 0.03

    def point(sim):
        dest = dest_fn(sim)
        if reach <= 0.0:
            return dest
        obj = box_fn(sim)[0]
        d = dest - obj
        d[:, 2] = 0.0
        dh = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)
        return dest - dh * (reach + half + RIM_GAP)

    return point


@register
class Push(CarryAction):
    name = "push"
    words = ("push", "slide", "shove")
    summary = "slide a free object along the table to the destination without lifting it"
    carry_lift = 0.0

    def height_term(self, f) -> str:
        return "-torch.abs(h).clamp(max=0.3)"

    def success_source(self, f) -> str:
        # the tolerance counts from the destination's rim (its half footprint), see dest_reach
        return super().success_source(f).replace(f"ok = dxy < {max(f.distance, self.min_tol)}",
                                                 f"ok = dxy < {max(f.distance, self.min_tol) + dest_reach(f):.4f}")

    def prior(self, sim, rs, f, init_q, cfg):
        box = object_box(f.object)
        return P.Sweep(sim, box, _rim_point(box, dest_point(rs, f, self.default_offset), f), cfg, steps=SWEEP_STEPS,
                       gap=GAP, tip_height=TIP_HEIGHT)

    def generic_prior(self, sim, rs, f, init_q, cfg):
        return self._prior(sim, rs, f, cfg, None)

    def decompose(self, ctx: StepContext) -> dict:
        return {"method": "RL", "control_joint": "arm",
                "success": f"the {ctx.word} is within 0.10 m of the edge of the "
                           f"{(ctx.target or 'goal').replace('_', ' ')} without being lifted"}
