#!/usr/bin/env python3
"""tests/integration/participant_library.sh: the Python module used wrongly, one way per MODE:
  no-step        a controller without on_state: refused at once, exit 2
  run-in-prepare run() called again from the prepare callback: refused (RuntimeError), the run fails
  unencodable    the step raises an exception whose message cannot be encoded: the run fails naming its type
  blocking       the prepare callback blocks for 60 s: SIGINT or SIGTERM still ends the process within 2 s
  pipelined      an actuator on pipeline_force (the exact shift, lead from actuator.delay)
PYTHON_MISUSE_MODE=MODE participant_python_misuse.py [participant options]"""
import os
import sys
import time

import qcar_participant as qp

mode = os.environ["PYTHON_MISUSE_MODE"]
p = qp.Participant(qp.ACTUATOR if mode == "pipelined" else qp.CONTROLLER, sys.argv)

if mode == "run-in-prepare":
    @p.on_prepare
    def prepare(config):
        p.run()

if mode == "blocking":
    @p.on_prepare
    def prepare(config):
        print("participant_python_misuse: preparing", flush=True)
        time.sleep(60)

if mode == "pipelined":
    queue = {}

    @p.on_prepare
    def prepare(config):
        lead = round(config.float("actuator.delay") * 1e9) // config.step_ns

        def consume(grant, command):
            queue[grant.step + lead] = command.force_n

        def produce(grant):
            return queue.pop(grant.step, 0.0)

        p.pipeline_force(lead, consume, produce)

if mode != "no-step" and mode != "pipelined":
    @p.on_state
    def step(grant, state):
        if mode == "unencodable" and grant.step == 5:
            raise ValueError("bad \udcff surrogate")
        return 0.0

sys.exit(p.run())
