"""Bookkeeping of a fault-injection run: which faulty frames got through, which clean ones did not.

For every frame the learning loop takes, and every arm, the ledger knows whether the frame was
corrupted (``sim.camera_faults``), what the fault did to that arm's hand pose (the corrupted
frame's pose against the clean frame's of the same instant: the experiment's side of the truth
boundary, never seen by learning) and whether the frame's pose ended in a teacher sample (it was
one of the agreeing frames of ``vision.consensus`` and the sample passed the screening).

A corrupted frame is *harmful* for an arm when it gives a hand pose more than ``HARM_MM`` from
the clean frame's (or a pose where the clean frame gives none).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bodyimage.sim.camera_faults import FAULT_KINDS, Fault
from bodyimage.vision.estimator import Observation

#: A corrupted frame that moves a hand pose by more than this is harmful, mm.
HARM_MM = 3.0
#: Why an arm's sample of a posture was not used: no two frames agreed (``vision.consensus``),
#: the estimate failed on the agreed pose (the estimation IK), the screening rejected it.
OUTCOMES = ("no_agreement", "estimate", "screening")


@dataclass
class FrameLedger:
    """Counts per arm-frame (one frame, one arm whose pose some frame of the posture gave).

    ``counts`` keys: ``clean`` (clean frames that gave the arm's hand pose), ``clean_rejected``
    (of those, the ones whose pose did not end in a teacher sample; a frame that agrees with the
    pose of a used sample counts as used: ``Estimate.frames``), ``clean_without_pose`` (clean
    frames in which vision's own checks found no pose: an ambiguous or unseen marker, no
    estimate to reject); ``corrupted``, ``corrupted_rejected``, ``harmful``,
    ``harmful_rejected``; ``by_kind`` per fault kind the same three corrupted counts;
    ``clean_rejected_by``: the clean frames rejected, per :data:`OUTCOMES`.
    ``largest_harm_used_mm``: the largest change of a corrupted frame that was used. An arm
    counts in a posture if some frame, clean or the clean version of a corrupted one, shows it.
    """

    counts: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        base = {k: 0 for k in ("clean", "clean_rejected", "corrupted", "corrupted_rejected")}
        base.update(clean_without_pose=0, harmful=0, harmful_rejected=0)
        base["largest_harm_used_mm"] = 0.0
        base["by_kind"] = {k: {"corrupted": 0, "rejected": 0, "harmful": 0} for k in FAULT_KINDS}
        base["clean_rejected_by"] = dict.fromkeys(OUTCOMES, 0)
        for key, value in base.items():
            self.counts.setdefault(key, value)

    def record(
        self,
        faults: list[tuple[Fault | None, Observation | None]],
        frames: list[Observation],
        used: dict[str, tuple[int, ...]],
        outcome: dict[str, str | None],
    ) -> None:
        """One posture: per frame its fault and the clean frame's poses (None when clean), the
        frames' poses as learning saw them, the frames each arm's estimate came from and, per
        arm, why its sample was not used (:data:`OUTCOMES`; None: it was)."""
        c = self.counts
        for side, why in outcome.items():
            truth = [
                frame if clean is None else clean
                for (_, clean), frame in zip(faults, frames, strict=True)
            ]
            if all(f.hands[side].pose is None for f in truth):
                continue  # the arm was not in view: nothing to accept or reject
            for k, ((fault, clean), frame) in enumerate(zip(faults, frames, strict=True)):
                taken = why is None and k in used.get(side, ())
                if fault is None:
                    if frame.hands[side].pose is None:
                        c["clean_without_pose"] += 1
                    elif not taken:
                        c["clean"] += 1
                        c["clean_rejected"] += 1
                        c["clean_rejected_by"][why or "no_agreement"] += 1
                    else:
                        c["clean"] += 1
                    continue
                harm = _harm_mm(clean.hands[side].pose, frame.hands[side].pose)
                harmful = harm > HARM_MM
                kind = c["by_kind"][fault.kind]
                kind["corrupted"] += 1
                kind["rejected"] += not taken
                kind["harmful"] += harmful
                c["corrupted"] += 1
                c["corrupted_rejected"] += not taken
                c["harmful"] += harmful
                c["harmful_rejected"] += harmful and not taken
                if taken and np.isfinite(harm):
                    c["largest_harm_used_mm"] = max(c["largest_harm_used_mm"], harm)

    def summary(self) -> dict:
        """The counts and the three shares the fault-injection floors are about (None: no frame
        of that kind)."""
        c = self.counts

        def share(part: str, whole: str) -> float | None:
            return c[part] / c[whole] if c[whole] else None

        return {
            **c,
            "harm_threshold_mm": HARM_MM,
            "share_harmful_rejected": share("harmful_rejected", "harmful"),
            "share_corrupted_rejected": share("corrupted_rejected", "corrupted"),
            "share_clean_rejected": share("clean_rejected", "clean"),
        }


def _harm_mm(clean: np.ndarray | None, corrupted: np.ndarray | None) -> float:
    """How far a corrupted frame moved a hand pose, mm (inf: a pose from nothing; 0: none)."""
    if corrupted is None:
        return 0.0
    if clean is None:
        return float("inf")
    return 1000.0 * float(np.linalg.norm(corrupted[:3, 3] - clean[:3, 3]))
