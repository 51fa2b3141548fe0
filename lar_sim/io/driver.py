"""One control period of the topic contract, shared by the headless run and the simulator node.

``StateEmitter.emit(meas, k)`` sends what the simulator publishes at period k: /clock and each
tether's top position every period (the controllers' inputs), the state topics at the
recording rate, markers at the marker rate and diagnostics once a second. ``emit`` is a callable
``(topic, type_name, t, message_dict)``: the headless run writes it to MCAP, the node publishes
it, so both produce the same topics with the same bytes.
"""

from __future__ import annotations

from lar_sim.io import messages as msgs
from lar_sim.physics.model import SystemModel
from lar_sim.simulation.stepping import Measurement


class StateEmitter:
    def __init__(self, model: SystemModel, period: float, emit):
        scn = model.scenario
        self.model = model
        self.emit_fn = emit
        self.names = msgs.tether_names(model.n_tethers)
        self.record_every = max(1, int(round(1.0 / (scn.recording.rate * period))))
        self.marker_every = max(1, int(round(1.0 / (scn.recording.marker_rate * period))))
        self.diag_every = max(1, int(round(1.0 / period)))

    def emit(self, meas: Measurement, k: int, final: bool = False, status: list | None = None):
        for topic, type_name, m in msgs.control_rate_messages(meas):
            self.emit_fn(topic, type_name, meas.t, m)
        if k % self.record_every == 0 or final:
            for topic, type_name, m in msgs.state_messages(meas, self.names):
                self.emit_fn(topic, type_name, meas.t, m)
        if k % self.marker_every == 0:
            self.emit_fn(*msgs.MARKERS, meas.t, msgs.markers(meas.t, meas, self.model))
        if k % self.diag_every == 0 and status is not None:
            self.emit_fn(*msgs.DIAGNOSTICS, meas.t, msgs.diagnostic_array(meas.t, status))


def status_list(meas: Measurement, rtf: float, rejected: int, reasons: list[str],
                deadline_misses: int = 0, slipped_periods: int = 0) -> list:
    """The /diagnostics statuses: real-time factor, slack tethers, failed and holding winches,
    rejections."""
    st = [(msgs.OK, "lar_sim/simulator", "running",
           {"real_time_factor": f"{rtf:.3f}", "sim_time": f"{meas.t:.3f}",
            "deadline_misses": deadline_misses, "slipped_periods": slipped_periods})]
    if meas.slack_segments:
        st.append((msgs.WARN, "lar_sim/tethers", f"{meas.slack_segments} slack segment(s)",
                   {"slack_segments": meas.slack_segments}))
    for i in range(len(meas.failed)):
        if meas.failed[i]:
            st.append((msgs.ERROR, f"lar_sim/winch_{i + 1}", "failed: tether cut, winch stopped",
                       {"tether": i + 1}))
    for i, h in enumerate(meas.holding):
        if h and not meas.failed[i]:
            st.append((msgs.WARN, f"lar_sim/winch_{i + 1}", "controller silent: winch holding",
                       {"tether": i + 1}))
    if reasons:
        st.append((msgs.ERROR, "lar_sim/commands", "rejected: " + "; ".join(reasons[-3:]),
                   {"rejected_total": rejected}))
    return st
