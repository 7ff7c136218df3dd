robot_add_library(api ALIAS api
  SOURCES src/time.cpp src/json.cpp src/messages_json.cpp
  DEPS Eigen3::Eigen nlohmann_json::nlohmann_json)
