// qcar-controller: the passive/SFC/DBC controller as a DDS participant.
#include "dds/participant_node.hpp"
#include "qcar.h"

int main(int argc, char** argv) { return qcar::dds::participant_main(qcar_ROLE_CONTROLLER, argc, argv); }
