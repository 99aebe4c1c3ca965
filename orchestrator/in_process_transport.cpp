#include "orchestrator/in_process_transport.hpp"

namespace qcar {

InProcessTransport::InProcessTransport(const Scenario& s)
    : plant_(s), actuator_(s.actuator, s.run.step_ns), controller_(make_controller(s)) {}

}  // namespace qcar
