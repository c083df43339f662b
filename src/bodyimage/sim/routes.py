"""Muscle routes that shift with posture and load: wire guides that give under the wire's pull.

A wire bends at each of its guides (the via points: over the humeral head, in the bicipital
groove, behind the elbow, around the ribs for the serratus). There it presses on the guide with
the resultant of the tension on both sides, ``F = T (û_in + û_out)``, which grows with the tension
and with the bend, i.e. with the load and the posture. Kengoro's guides are grooves in printed
bone under a soft cover, and a wire on a rounded bone surface slides sideways under that push: the
guide point moves by ``F / k`` toward the chord, up to the groove's wall. The geometric model
keeps every via point where the CAD has it.

Magnitudes, at severity 1: ``k`` = 30 N/mm. Reasoning: a 1.5-2 mm wire pressing a ~10 mm long
groove in a ~3 mm polyurethane or silicone cover (E ~ 5 MPa, contact ~2 × 10 mm²) gives
E A / t ≈ 33 N/mm; a wire free to slide sideways on a smooth rounded surface is softer still.
A wire at 100 N over a 60° bend pushes with 100 N: ~3 mm. Stop at 3 mm (the groove's depth
and width). ×exp(N(0, 0.3)) per guide (cover thickness, print). The compliance (1/k) and its
spread scale with the severity (docs/architecture.md, "Severity"); the stop does not.

The guides' own dynamics (grams on tens of N/mm: kHz) are far faster than the arm's, so they are
quasi-static here: at every refresh of the muscle units each guide moves a share ``RELAXATION``
of the way to its equilibrium under the wires' present pull (the fixed point is stable for any
wire stiffness: the share keeps the loop gain below 2), and MuJoCo's tendon paths use the moved
sites from the next step on.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from bodyimage.compiled import maximum, minimum
from bodyimage.exceptions import InvalidInputError

GUIDE_STIFFNESS = 3.0e4  # N/m
GUIDE_STIFFNESS_LOGSTD = 0.3
GUIDE_STOP = 0.003  # m
#: Share of the way to equilibrium per refresh (8 ms): a time constant of ~30 ms. With the
#: loop gain 4 sin²(φ/2) k_wire / k_guide of a stiff wire (up to ~4), 0.25 keeps |1 − β(1 + g)|
#: below 1.
RELAXATION = 0.25


@dataclass(frozen=True)
class GuideParams:
    """The compliant guides of one robot.

    Attributes:
        sites: via-point site names, one guide each.
        stiffness: N/m per guide (isotropic, in the guide's bone frame).
        stop: largest shift of a guide from its built position, m.
    """

    sites: tuple[str, ...]
    stiffness: np.ndarray
    stop: float = GUIDE_STOP


def guide_sites(paths: list[list[str]]) -> tuple[str, ...]:
    """The muscles' guides: every site inside a muscle's nominal path (its via points: neither
    origin nor insertion), sorted."""
    return tuple(sorted({s for path in paths for s in path[1:-1]}))


def draw_guides(sites: tuple[str, ...], rng: np.random.Generator, severity: float) -> GuideParams:
    """Stiffness of each guide at ``severity`` (> 0): compliance and spread scale with it."""
    z = rng.standard_normal(len(sites))
    k = GUIDE_STIFFNESS * np.exp(severity * GUIDE_STIFFNESS_LOGSTD * z) / severity
    return GuideParams(sites=sites, stiffness=k)


class CompliantGuides:
    """The guides of a compiled plant: moves their sites with the wires' pull at each refresh.

    Args:
        params: which sites and how stiff.
        model, data: the compiled plant (its ``site_pos`` is edited in place).
        n_muscles: the muscles are the model's first tendons and first actuators, in order
            (their pull is ``−actuator_force``).
    """

    def __init__(
        self, params: GuideParams, model: mujoco.MjModel, data: mujoco.MjData, n_muscles: int
    ):
        self.model, self.data = model, data
        self._force = data.actuator_force[:n_muscles]  # view: −tension, N
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in params.sites]
        if min(ids, default=0) < 0:
            missing = [s for s, i in zip(params.sites, ids, strict=True) if i < 0]
            raise InvalidInputError(f"Guide sites not in the model: {missing}.")
        self._site = np.array(ids, dtype=int)
        self._body = model.site_bodyid[self._site]
        self.built = model.site_pos[self._site].copy()  # the guides' positions as built, m
        self._compliance = 1.0 / np.asarray(params.stiffness, float)
        self._stop = float(params.stop)
        # Each (tendon, guide) pair and the guide's rank among the sites of the tendon's path:
        # at run time its point is that site's among the path's points (a wrapping geom adds 0
        # or 2 tangent points, ``wrap_obj`` ≥ 0; a site one, ``wrap_obj`` −1).
        index = {int(s): g for g, s in enumerate(self._site)}
        tendons, guides, rank = [], [], []
        for t in range(n_muscles):
            adr, num = model.tendon_adr[t], model.tendon_num[t]
            kinds = model.wrap_type[adr : adr + num]
            objs = model.wrap_objid[adr : adr + num]
            is_site = kinds == mujoco.mjtWrap.mjWRAP_SITE
            for w in range(1, num - 1):  # interior points only
                if not is_site[w] or int(objs[w]) not in index:
                    continue
                tendons.append(t)
                guides.append(index[int(objs[w])])
                rank.append(int(np.count_nonzero(is_site[:w])))
        self._t = np.array(tendons, dtype=int)
        self._g = np.array(guides, dtype=int)
        self._rank = np.array(rank, dtype=int)
        self.shift = np.zeros((len(ids), 3))  # current shift of each guide, bone frame, m

    def reset(self) -> None:
        """Guides back where they were built."""
        self.shift[:] = 0.0
        self.model.site_pos[self._site] = self.built

    @property
    def sites(self) -> np.ndarray:
        """Site ids of the guides, in the order of :attr:`shift` and :attr:`built`."""
        return self._site.copy()

    @property
    def pair_tendons(self) -> np.ndarray:
        """The tendon id of each (tendon, guide) pair, in :meth:`path_points`' order."""
        return self._t.copy()

    def path_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Where each tendon's path passes its guides: (points (P, 3) in the world, m; the site
        id of each point's guide (P,)), one row per (tendon, guide) pair, as last computed."""
        return self.data.wrap_xpos.reshape(-1, 3)[self._path_index()], self._site[self._g]

    def _path_index(self) -> np.ndarray:
        d = self.data
        return np.array(
            [
                _site_point(d.wrap_obj.reshape(-1), d.ten_wrapadr[t], d.ten_wrapnum[t], r)
                for t, r in zip(self._t, self._rank, strict=True)
            ],
            dtype=int,
        )

    def update(self) -> None:
        """Move each guide a share of the way to its equilibrium under the present pull.

        Compiled (:func:`_move_guides`): the NumPy formulation it replaced
        (``tests/sim_refresh_reference.py``), operation by operation, bit for bit."""
        d = self.data
        _move_guides(
            self._force, self._t, self._rank, d.wrap_obj.reshape(-1), d.ten_wrapadr, d.ten_wrapnum,
            d.wrap_xpos.reshape(-1, 3), self._g, d.xmat, self._body, self._compliance,
            self._stop, self.shift, self.built, self.model.site_pos, self._site,
        )  # fmt: skip


@numba.njit(cache=True, nogil=True)
def _site_point(wrap_obj, adr, num, rank):
    """Index in the path points of the ``rank``-th site point (0-based) of the tendon whose
    points are ``adr`` … ``adr + num - 1`` (``wrap_obj`` −1 marks a site's point)."""
    seen = 0
    for k in range(adr, adr + num):
        if wrap_obj[k] == -1:
            if seen == rank:
                return k
            seen += 1
    return -1


@numba.njit(cache=True, nogil=True)
def _move_guides(
    actuator_force, tendon, rank, wrap_obj, wrapadr, wrapnum, points, guide, xmat, body,
    compliance, stop, shift, built, site_pos, site,
):  # fmt: skip
    """The guides' refresh (module docstring) on MuJoCo's arrays. Sums run in the order
    NumPy's did: the pairs in order, then x, y, z."""
    force = np.zeros((site.shape[0], 3))  # each guide's pull, world frame, N
    for j in range(tendon.shape[0]):
        t = tendon[j]
        tension = maximum(-actuator_force[t], 0.0)
        k = _site_point(wrap_obj, wrapadr[t], wrapnum[t], rank[j])
        px, py, pz = points[k, 0], points[k, 1], points[k, 2]
        ax, ay, az = points[k - 1, 0] - px, points[k - 1, 1] - py, points[k - 1, 2] - pz
        bx, by, bz = points[k + 1, 0] - px, points[k + 1, 1] - py, points[k + 1, 2] - pz
        na = maximum(np.sqrt((ax * ax + ay * ay) + az * az), 1e-9)
        nb = maximum(np.sqrt((bx * bx + by * by) + bz * bz), 1e-9)
        g = guide[j]
        force[g, 0] += (ax / na + bx / nb) * tension
        force[g, 1] += (ay / na + by / nb) * tension
        force[g, 2] += (az / na + bz / nb) * tension
    for s in range(site.shape[0]):
        r = xmat[body[s]]
        f0, f1, f2 = force[s, 0], force[s, 1], force[s, 2]
        t0 = ((r[0] * f0 + r[3] * f1) + r[6] * f2) * compliance[s]  # Rᵀ F: the bone frame
        t1 = ((r[1] * f0 + r[4] * f1) + r[7] * f2) * compliance[s]
        t2 = ((r[2] * f0 + r[5] * f1) + r[8] * f2) * compliance[s]
        norm = np.sqrt((t0 * t0 + t1 * t1) + t2 * t2)
        factor = minimum(1.0, stop / maximum(norm, 1e-12))
        for a, ta in enumerate((t0 * factor, t1 * factor, t2 * factor)):
            shift[s, a] += RELAXATION * (ta - shift[s, a])
            site_pos[site[s], a] = built[s, a] + shift[s, a]
