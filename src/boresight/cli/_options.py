"""Options shared by several commands."""


def add_smoother_window(p):
    """``--smoother-window N`` of the commands that rebuild the cluster attitude of a pass."""
    p.add_argument(
        "--smoother-window",
        type=int,
        metavar="N",
        help="cluster smoother window [samples, odd] for this pass (default 121, 15 s at 8 Hz, whatever the "
        "calibration's; docs/accuracy.md)",
    )


def add_telemetry_map(p):
    """``--telemetry-map FILE`` of the commands that read a run's telemetry."""
    p.add_argument(
        "--telemetry-map",
        metavar="FILE",
        help="telemetry mapping TOML for flight data in other layouts (default RUN_DIR/telemetry.toml "
        "when present; docs/flight-data.md)",
    )
