// The connection table (dds/connections.hpp): the ports each role reads
// from it, the road preview as its second port, and who takes part.
#include "dds/connections.hpp"

#include <gtest/gtest.h>

#include <string>

#include "dds/roles.hpp"
#include "qcar.h"
#include "test_support.hpp"

namespace qcar::dds {
namespace {

using qcar::testing::scenario_with;

// The graph's numbers are the wire's: outside participants use idl/qcar.idl's names.
TEST(RunGraph, RoleAndActionNumbersAreTheIdlsConstants) {
  const std::pair<const char*, std::int32_t> idl_roles[] = {
      {"orchestrator", qcar_ROLE_ORCHESTRATOR}, {"plant", qcar_ROLE_PLANT},
      {"controller", qcar_ROLE_CONTROLLER},     {"actuator", qcar_ROLE_ACTUATOR},
      {"sensor link", qcar_ROLE_SENSOR_LINK},   {"command link", qcar_ROLE_COMMAND_LINK}};
  for (const auto& [name, number] : idl_roles) EXPECT_EQ(graph::role_named(name).number, number) << name;
  // Each action the IDL names is its role's stage (a graph with more
  // components has more stages; these stay).
  const std::pair<std::int32_t, std::int32_t> idl_actions[] = {{qcar_ROLE_PLANT, qcar_ACTION_PLANT_SAMPLE},
                                                               {qcar_ROLE_CONTROLLER, qcar_ACTION_CONTROLLER_COMMAND},
                                                               {qcar_ROLE_ACTUATOR, qcar_ACTION_ACTUATOR_APPLY},
                                                               {qcar_ROLE_PLANT, qcar_ACTION_PLANT_ADVANCE}};
  for (const auto& [role, action] : idl_actions) EXPECT_NE(graph::stage_of(role, action), nullptr) << action;
  for (const graph::Stage& st : graph::stages()) EXPECT_NE(st.action, qcar_ACTION_END);
}

TEST(Connections, EachRoleReadsAndWritesItsLockstepRowBesideThePreview) {
  // The preview row has the same ends as the sensor row: the lockstep's
  // lookups must not take it for the controller's input or the plant's output.
  const Scenario s = scenario_with({"controller.type=dbc", "controller.road=preview"});
  EXPECT_STREQ(connection_into(qcar_ROLE_CONTROLLER).name, "sensor");
  EXPECT_STREQ(connection_from(qcar_ROLE_PLANT).name, "sensor");
  const InputPort controller_in = input_port(qcar_ROLE_CONTROLLER, s);
  EXPECT_STREQ(controller_in.topic, "qcar_sensor");
  EXPECT_EQ(controller_in.producer, qcar_ROLE_PLANT);
  EXPECT_EQ(output_port(qcar_ROLE_PLANT, s).consumer, qcar_ROLE_CONTROLLER);
  EXPECT_STREQ(input_port(qcar_ROLE_PLANT, s).topic, "qcar_applied_force");
}

// `role`'s preview port in `s`: on the preview topic, 17 steps ahead,
// publishing (or else reading) with `peer` at the other end.
void expect_preview_port(const Scenario& s, std::int32_t role, bool publishes, std::int32_t peer) {
  const auto port = ahead_port(role, s);
  ASSERT_TRUE(port.has_value()) << role_name(role);
  EXPECT_STREQ(port->topic, "qcar_road_preview");
  EXPECT_EQ(port->publishes, publishes);
  EXPECT_EQ(port->reads, !publishes);
  EXPECT_EQ(port->peer, peer);
  EXPECT_EQ(port->horizon_steps, 17);
}

TEST(Connections, TheRoadPreviewIsAPortOfThePlantAndTheControllerWhenTheScenarioUsesIt) {
  const Scenario s = scenario_with({"controller.type=dbc", "controller.road=preview", "controller.preview=0.017"});
  expect_preview_port(s, qcar_ROLE_PLANT, true, qcar_ROLE_CONTROLLER);
  expect_preview_port(s, qcar_ROLE_CONTROLLER, false, qcar_ROLE_PLANT);
  EXPECT_FALSE(ahead_port(qcar_ROLE_ACTUATOR, s).has_value());
}

TEST(Connections, WithoutThePreviewNoRoleHasAPortBesideTheLockstep) {
  for (const char* road : {"controller.road=ignore", "controller.road=estimate"}) {
    const Scenario dbc = scenario_with({"controller.type=dbc", road});
    EXPECT_FALSE(ahead_port(qcar_ROLE_PLANT, dbc).has_value()) << road;
    EXPECT_FALSE(ahead_port(qcar_ROLE_CONTROLLER, dbc).has_value()) << road;
  }
  // A state feedback takes no preview, whatever controller.road says.
  const Scenario sfc = scenario_with({"controller.type=sfc", "controller.road=preview"});
  EXPECT_FALSE(ahead_port(qcar_ROLE_PLANT, sfc).has_value());
  EXPECT_EQ(road_preview_steps(sfc), -1);
}

TEST(Connections, ARunsRolesAreItsRowsEndsAndTheRelaysItUses) {
  const Scenario lockstep = scenario_with({"controller.type=dbc", "controller.road=preview"});
  EXPECT_EQ(run_roles(lockstep),
            (std::vector<std::int32_t>{qcar_ROLE_PLANT, qcar_ROLE_CONTROLLER, qcar_ROLE_ACTUATOR}));
  const Scenario relayed_run = scenario_with({"run.pacing=realtime", "run.wall_clock_links=qcar-link"});
  EXPECT_EQ(run_roles(relayed_run),
            (std::vector<std::int32_t>{qcar_ROLE_PLANT, qcar_ROLE_CONTROLLER, qcar_ROLE_ACTUATOR, qcar_ROLE_SENSOR_LINK,
                                       qcar_ROLE_COMMAND_LINK}));
  const InputPort via_relay = input_port(qcar_ROLE_CONTROLLER, relayed_run);
  EXPECT_STREQ(via_relay.topic, "qcar_sensor_delivered");
  EXPECT_EQ(via_relay.producer, qcar_ROLE_SENSOR_LINK);
  EXPECT_EQ(output_port(qcar_ROLE_PLANT, relayed_run).consumer, qcar_ROLE_SENSOR_LINK);
  EXPECT_EQ(connection_named("preview")->relay, 0);  // not relayable: qcar-link --link lists sensor and command
  EXPECT_EQ(connection_named("nonsense"), nullptr);
}

}  // namespace
}  // namespace qcar::dds
