// qcar-actuator: the transport-delay actuator as a DDS participant.
#include "dds/participant_node.hpp"
#include "qcar.h"

int main(int argc, char** argv) { return qcar::dds::participant_main(qcar_ROLE_ACTUATOR, argc, argv); }
