#!/usr/bin/env python3
"""tests/integration/participant_library.sh: a Python controller whose step raises at step 10."""
import sys

import qcar_participant as qp

p = qp.Participant(qp.CONTROLLER, sys.argv)


@p.on_state
def step(grant, state):
    if grant.step == 10:
        return 1 / 0
    return 0.0


sys.exit(p.run())
