#!/usr/bin/env python3
"""A controller in Python on libqcar-participant (docs/participant-library.md):
passive (U = 0) or state feedback (U = K X), by the run's controller.type and
controller.gain. It takes qcar-controller's place in an attached run:
  python3 controller.py --run NAME &   then: qcar run SCENARIO --attach --run NAME --out DIR
Only the standard library and the qcar_participant module the package installs."""
import sys

import qcar_participant as qp

participant = qp.Participant(qp.CONTROLLER, sys.argv)
law = {}


@participant.on_prepare
def prepare(config):
    law["type"] = config.str("controller.type")
    law["k"] = config.floats("controller.gain")
    if law["type"] not in ("passive", "sfc"):
        raise qp.ConfigError("this example implements controller.type passive and sfc")


@participant.on_state
def step(grant, state):
    if law["type"] == "passive":
        return 0.0
    k, x = law["k"], state.x
    # Summed in the order qcar's Eigen build uses: bit for bit qcar-controller's.
    return (k[0] * x[0] + k[2] * x[2]) + (k[1] * x[1] + k[3] * x[3])


sys.exit(participant.run())
