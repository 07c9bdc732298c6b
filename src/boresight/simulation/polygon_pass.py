"""The Earth-observation pass of a scenario's ``[polygon]`` section ([SB] Sec. 7), truth inside.

After the ACAC scan of :func:`~boresight.simulation.run.simulate`, on the same time axis (``t_s``
from the one scenario epoch; the scenario requires the pass to start after the scan ends),
:func:`simulate_polygon_pass` simulates an Earth-observation pass:

* the programmed motion :func:`~boresight.simulation.programmed_motion.polygon_program` over the
  strip of ``[polygon]`` (on the ground track at ``t_mid_s`` by default), with the nominal CCD
  geometry the ground software assumes;
* the body: the attitude control realises the program for the telescope *as calibrated cold*, i.e.
  ``q_BI(t) = conj(q_VB_cold) ∘ q_VI_program(t)`` with the true cold ``q_VB = q_VS ∘ q_SB`` (an ideal
  cold calibration on board; no residual motion is added during the pass);
* the telescope is warm: ``q_VB_warm = quat_from_rotvec(warm_shift) ∘ q_VB_cold``, so the true
  ``q_VA_warm = quat_from_rotvec(warm_shift) ∘ q_VA_cold`` (V axes), and the true line of sight is
  off the program by the shift;
* the star trackers of the same cluster (same true mounts, noise, exclusions, time-tag offsets)
  over the programmed interval ± :data:`~boresight.simulation.scenario_schema.POLYGON_TRACKER_MARGIN_S`;
  their records are merged with the ACAC ones in one ``star_trackers.csv``;
* the reference points (``points_csv`` or drawn) and their TDI registrations with the true, warm
  attitude (:func:`~boresight.simulation.ground_points.register_ground_points`: light time,
  aberration, cloud, survey error);
* the residual image motion of the program ([SB] Eq. (5),
  :func:`~boresight.instruments.image_motion.residual_image_motion`) for the truth statistics.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..attitude import compose, conj, quat_from_rotvec, rotate
from ..constants import ARCSEC, DEG
from ..errors import InputError
from .scenario_schema import POLYGON_TRACKER_MARGIN_S

__all__ = ["PolygonPass"]


@dataclass(frozen=True, eq=False)
class PolygonPass:
    """A simulated polygon pass (module docstring), truth inside.

    Attributes
    ----------
    scan : PolygonScan
        The strip request (start point, azimuth, programmed interval, line period).
    program : ProgrammedMotion
        The programmed CCD attitude q_VI(t) (nominal CCD mount).
    points : ReferencePoints
        Surveyed reference points (what ``ground_points.csv`` holds).
    registrations : GroundRegistrations
        Their TDI registrations (``ground_transits.csv``), truth inside.
    tracker_samples : tuple of StarTrackerSamples
        Per head over ``t_trackers_s``.
    t_trackers_s : (float, float)
        Interval of the pass's tracker samples [s].
    q_VB_cold, q_VB_warm : ndarray, shape (4,)
        True telescope CCD frame in the body before (ACAC) and during the pass.
    q_VA_cold, q_VA_warm : ndarray, shape (4,)
        The true alignments calibrate and refine estimate.
    image_motion : dict
        :meth:`~boresight.instruments.image_motion.ResidualImageMotion.summary` of the program.
    """

    scan: object
    program: object
    points: object
    registrations: object
    tracker_samples: tuple
    t_trackers_s: tuple
    q_VB_cold: np.ndarray
    q_VB_warm: np.ndarray
    q_VA_cold: np.ndarray
    q_VA_warm: np.ndarray
    image_motion: dict

    def q_BI(self, t):
        """True body attitude during the pass, shape ``t.shape + (4,)``."""
        return compose(conj(self.q_VB_cold), self.program.q_VI(t))

    def omega_BI_B(self, t):
        """True body rate [rad/s], B axes."""
        return rotate(conj(self.q_VB_cold), self.program.omega_VI_V(t))

    def q_VI(self, t):
        """True (warm) CCD attitude q_VI(t)."""
        return compose(self.q_VB_warm, self.q_BI(t))

    def omega_VI_V(self, t):
        """True CCD rate [rad/s], V axes."""
        return rotate(self.q_VB_warm, self.omega_BI_B(t))


def _polygon_scan(world):
    from .programmed_motion import PolygonScan, pass_under_track

    p = world.scenario.polygon
    T_line = p.line_period_ms * 1e-3
    if p.start_lat_deg is None:
        scan = pass_under_track(
            world.orbit,
            world.epoch,
            p.t_mid_s,
            p.duration_s,
            T_line,
            world.geometry.nominal(),
            cross_track_m=p.cross_track_m,
        )
        return dataclasses.replace(scan, height=p.height_m)
    return PolygonScan(
        lat=p.start_lat_deg * DEG,
        lon=p.start_lon_deg * DEG,
        height=p.height_m,
        azimuth=p.azimuth_deg * DEG,
        t_start_s=p.t_mid_s - 0.5 * p.duration_s,
        duration_s=p.duration_s,
        line_period_s=T_line,
    )


def _polygon_points(world, program, points):
    from .ground_points import polygon_reference_points

    p = world.scenario.polygon
    if p.points_csv:
        if points is None:
            raise InputError(
                f"scenario [polygon] points_csv = {p.points_csv!r}: the surveyed points are read by the io"
                " layer and passed as points= (boresight.io.ground_files.read_ground_points; "
                "boresight.jobs.simulate.simulate_to_dir does both)"
            )
        return points
    if points is not None:
        raise InputError("points= given, but the scenario's [polygon] has no points_csv")
    return polygon_reference_points(
        program,
        world.rngs["pass_points"],
        p.n_points,
        half_width_m=p.half_width_m,
        height_sigma_m=p.height_sigma_m,
    )


def simulate_polygon_pass(world, points=None):
    """The Earth-observation pass of ``scenario.polygon`` (module docstring), or None.

    ``points``: the :class:`~boresight.simulation.ground_points.ReferencePoints` of the scenario's
    ``points_csv`` (read by the io layer); None when the points are drawn from the seed.
    """
    from ..instruments.image_motion import residual_image_motion
    from .ground_points import register_ground_points, transit_time_guess
    from .programmed_motion import polygon_program

    sc = world.scenario
    p = sc.polygon
    if p is None:
        return None
    geo = world.geometry
    scan = _polygon_scan(world)
    margin = POLYGON_TRACKER_MARGIN_S
    program = polygon_program(
        world.orbit, world.epoch, scan, geo.nominal(), knot_step_s=p.knot_step_s, margin_s=margin + 2.0
    )
    points = _polygon_points(world, program, points)
    q_VB_cold = compose(geo.q_VS, world.q_SB)
    q_VB_warm = compose(quat_from_rotvec(np.asarray(p.warm_shift_arcsec) * ARCSEC), q_VB_cold)
    q_AB = world.cluster.true_q_AB()
    t0, t1 = scan.t_start_s - margin, scan.t_start_s + scan.duration_s + margin

    def q_BI(t):
        return compose(conj(q_VB_cold), program.q_VI(t))

    samples = world.cluster.simulate(q_BI, t0, t1, world.orbit, world.rngs["pass_trackers"])
    q_SV = conj(geo.q_VS)

    def q_SI(t):
        return compose(q_SV, compose(q_VB_warm, q_BI(t)))

    def omega_SI_S(t):
        w_B = rotate(conj(q_VB_cold), program.omega_VI_V(t))
        return rotate(compose(q_SV, q_VB_warm), w_B)

    reg = register_ground_points(
        geo,
        q_SI,
        omega_SI_S,
        world.orbit,
        world.epoch,
        points,
        transit_time_guess(program, points.r_E()),
        rng=world.rngs["pass_telescope"],
        sigma_arcsec=p.centroid_sigma_arcsec,
        drift_sigma_px=sc.noise.drift_sigma_px,
        cloud_fraction=p.cloud_fraction,
        position_sigma_m=p.position_sigma_m,
    )
    t_im = scan.t_start_s + np.linspace(0.0, scan.duration_s, 21)
    im = residual_image_motion(
        geo.nominal(), world.epoch, t_im, program.q_SI, program.omega_SI_S, world.orbit, scan.line_period_s,
        height=scan.height,
    )  # fmt: skip
    return PolygonPass(
        scan=scan,
        program=program,
        points=points,
        registrations=reg,
        tracker_samples=samples,
        t_trackers_s=(float(t0), float(t1)),
        q_VB_cold=q_VB_cold,
        q_VB_warm=q_VB_warm,
        q_VA_cold=compose(q_VB_cold, conj(q_AB)),
        q_VA_warm=compose(q_VB_warm, conj(q_AB)),
        image_motion=im.summary(),
    )
