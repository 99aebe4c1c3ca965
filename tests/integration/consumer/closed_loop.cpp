// The lockstep loop of one step, k = 0..N, written against the installed
// component libraries: X(t_N) must equal row N of qcar simulate.
//   closed_loop SCENARIO  ->  prints x1,x2,x1',x2' at the last step
#include <cstdio>
#include <exception>

#include "actuator/transport_delay.hpp"
#include "controller/controller.hpp"
#include "plant/plant.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: closed_loop SCENARIO\n");
    return 2;
  }
  try {
    const qcar::Scenario scenario = qcar::load_scenario(argv[1], {});
    qcar::QuarterCarPlant plant(scenario);
    qcar::TransportDelayActuator actuator(scenario.actuator, scenario.run.step_ns);
    const auto controller = qcar::make_controller(scenario);
    const std::int64_t last = scenario.run.steps();
    for (std::int64_t k = 0; k < last; ++k) {
      const qcar::ForceSample command = controller->command(plant.sample(k));
      plant.advance(actuator.apply(command));
    }
    const auto x = plant.sample(last).state;
    std::printf("%.17g,%.17g,%.17g,%.17g\n", x[0], x[1], x[2], x[3]);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "closed_loop: error: %s\n", e.what());
    return 2;
  }
}
