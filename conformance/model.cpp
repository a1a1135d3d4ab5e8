// Reading the nodes model: see model.h.
#include "model.h"

#include <tinyxml2.h>

#include <map>
#include <stdexcept>

namespace conformance
{
namespace
{

// -- the nodes model ---------------------------------------------------------------------

PortType parsePortType(const std::string& name)
{
  static const std::map<std::string, PortType> known = {
    { "", PortType::Any },
    { "AnyTypeAllowed", PortType::Any },
    { "BT::AnyTypeAllowed", PortType::Any },
    { "int", PortType::Int },
    { "unsigned", PortType::Unsigned },
    { "unsigned int", PortType::Unsigned },
    { "long", PortType::Long },
    { "unsigned long", PortType::UnsignedLong },
    { "double", PortType::Double },
    { "float", PortType::Float },
    { "bool", PortType::Bool },
    { "std::string", PortType::String },
    { "string", PortType::String },
  };
  auto it = known.find(name);
  if(it == known.end())
  {
    throw std::runtime_error("port type [" + name +
                             "] is not one the harness can register (int, unsigned int, "
                             "long, unsigned long, double, float, bool, std::string, or "
                             "none)");
  }
  return it->second;
}

BT::NodeType parseKind(const std::string& tag)
{
  if(tag == "Action")
    return BT::NodeType::ACTION;
  if(tag == "Condition")
    return BT::NodeType::CONDITION;
  if(tag == "Control")
    return BT::NodeType::CONTROL;
  if(tag == "Decorator")
    return BT::NodeType::DECORATOR;
  return BT::NodeType::UNDEFINED;
}

}  // namespace

std::vector<ModelNode> readNodesModel(const std::string& path)
{
  tinyxml2::XMLDocument doc;
  if(doc.LoadFile(path.c_str()) != tinyxml2::XML_SUCCESS)
  {
    throw std::runtime_error(path + ": " + doc.ErrorStr());
  }
  const auto* root = doc.RootElement();
  const auto* model = root ? root->FirstChildElement("TreeNodesModel") : nullptr;
  if(!model)
  {
    throw std::runtime_error(path + ": no <TreeNodesModel> under <root>");
  }
  std::vector<ModelNode> nodes;
  for(const auto* el = model->FirstChildElement(); el; el = el->NextSiblingElement())
  {
    const std::string tag = el->Name();
    if(tag == "SubTree")
    {
      continue;  // subtree models belong to the files that define the trees
    }
    ModelNode node;
    node.kind = parseKind(tag);
    const char* id = el->Attribute("ID");
    if(node.kind == BT::NodeType::UNDEFINED || !id)
    {
      throw std::runtime_error(path + ":" + std::to_string(el->GetLineNum()) + ": <" + tag +
                               "> is not <Action|Condition|Control|Decorator ID=...>");
    }
    node.id = id;
    const std::pair<const char*, BT::PortDirection> tags[] = {
      { "input_port", BT::PortDirection::INPUT },
      { "output_port", BT::PortDirection::OUTPUT },
      { "inout_port", BT::PortDirection::INOUT },
    };
    for(const auto* p = el->FirstChildElement(); p; p = p->NextSiblingElement())
    {
      for(const auto& [port_tag, direction] : tags)
      {
        if(std::string(p->Name()) != port_tag)
          continue;
        ModelPort port;
        port.name = p->Attribute("name") ? p->Attribute("name") : "";
        port.direction = direction;
        port.type_name = p->Attribute("type") ? p->Attribute("type") : "";
        port.type = parsePortType(port.type_name);
        if(const char* def = p->Attribute("default"))
        {
          port.has_default = true;
          port.default_value = def;
        }
        node.ports.push_back(port);
      }
    }
    nodes.push_back(node);
  }
  return nodes;
}

template <typename T>
BT::PortInfo typedPort(BT::PortDirection direction)
{
  return BT::CreatePort<T>(direction, "x").second;
}

BT::PortInfo portInfo(const ModelPort& port)
{
  BT::PortInfo info;
  switch(port.type)
  {
    case PortType::Any:
      info = typedPort<BT::AnyTypeAllowed>(port.direction);
      break;
    case PortType::Int:
      info = typedPort<int>(port.direction);
      break;
    case PortType::Unsigned:
      info = typedPort<unsigned>(port.direction);
      break;
    case PortType::Long:
      info = typedPort<long>(port.direction);
      break;
    case PortType::UnsignedLong:
      info = typedPort<unsigned long>(port.direction);
      break;
    case PortType::Double:
      info = typedPort<double>(port.direction);
      break;
    case PortType::Float:
      info = typedPort<float>(port.direction);
      break;
    case PortType::Bool:
      info = typedPort<bool>(port.direction);
      break;
    case PortType::String:
      info = typedPort<std::string>(port.direction);
      break;
  }
  if(port.has_default)
  {
    info.setDefaultValue(port.default_value);
  }
  return info;
}

}  // namespace conformance
