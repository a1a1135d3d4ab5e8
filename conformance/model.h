// The nodes model (`digsite trees nodes-model`) as the conformance harness reads it.
#pragma once

#include <behaviortree_cpp/basic_types.h>

#include <string>
#include <vector>

namespace conformance
{

enum class PortType
{
  Any,
  Int,
  Unsigned,
  Long,
  UnsignedLong,
  Double,
  Float,
  Bool,
  String
};

struct ModelPort
{
  std::string name;
  BT::PortDirection direction = BT::PortDirection::INPUT;
  std::string type_name;  // as written in the model ("" = untyped)
  PortType type = PortType::Any;
  bool has_default = false;
  std::string default_value;
};

struct ModelNode
{
  std::string id;
  BT::NodeType kind = BT::NodeType::ACTION;
  std::vector<ModelPort> ports;
};

// The <Action|Condition|Control|Decorator> entries of a file's <TreeNodesModel>.
std::vector<ModelNode> readNodesModel(const std::string& path);

// The typed BT::PortInfo of a model port (with its default).
BT::PortInfo portInfo(const ModelPort& port);

}  // namespace conformance
