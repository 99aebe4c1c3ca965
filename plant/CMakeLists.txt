add_library(qcar_plant STATIC
  plant.cpp
  quarter_car.cpp
  road.cpp)
target_link_libraries(qcar_plant PUBLIC qcar_common PRIVATE qcar_warnings)
