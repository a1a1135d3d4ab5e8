// digsite's conformance harness: the real BehaviorTree.CPP loads and ticks digsite's tree files.
//
//   btcpp-conformance --nodes-model MODEL.xml [--run NAME[:ID=PATTERN,...]]... [--max-ticks N]
//                     FILE...
//
// Every node of MODEL.xml (`digsite trees nodes-model`) is registered as a stand-in with its
// kind and its typed ports (defaults included). Each FILE is loaded with
// BehaviorTreeFactory::createTreeFromFile (BT.CPP resolves its <include>s) and ticked once per
// --run, from a fresh tree each time. A stand-in leaf reads every input port the tree binds
// (typed, as BT.CPP converts it), writes every bound output port, and returns the outcome its
// PATTERN gives: S (success) or F (failure), one letter per completion of that node instance,
// the pattern repeating. Actions take one RUNNING tick first, like any asynchronous skill.
// digsite's own controls (RecoveryNode, PauseUnless, RepeatUntil) are registered with
// digsite's semantics (trees/controls.py); any other Control of the model acts as a Sequence,
// any other Decorator passes its child's status through.
//
// The MODEL file itself is checked too: BT.CPP parses it, and a tree built from one instance of
// every model node (each port at its default, or a typed literal when it has none) is ticked.
//
// A rule of BT.CPP 4.9.1 and later is checked on every loaded tree: a numeric literal written
// on a SubTree port (or a SubTree model's default) becomes an entry typed `int`, so it may only
// reach an untyped port or, for an integer literal, an `int` port; anywhere else (unsigned,
// double, std::string) 4.9.1+ refuses the tree ("port [x] was initially created with type
// [int] and, later type [unsigned int] was used"). 4.8.x stores the literal as a string, so
// the harness finds such entries before the first tick: string values already in a blackboard.
//
// Output: one JSON object per line and file: file, loaded, ticked, error, btcpp, runs (name,
// status, ticks, completed: successful completions per node ID), violations (the 4.9.1 rule).
// Exit status 0 when every file loaded and ticked, 1 otherwise, 2 for bad arguments.

#include <behaviortree_cpp/bt_factory.h>
#include <behaviortree_cpp/control_node.h>
#include <behaviortree_cpp/decorator_node.h>

#include <tinyxml2.h>

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace
{

// -- the nodes model ---------------------------------------------------------------------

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

// -- what a run scripts and counts -------------------------------------------------------

struct RunSpec
{
  std::string name;
  std::map<std::string, std::string> patterns;  // node ID -> "SSF" ...
};

struct RunState
{
  const RunSpec* spec = nullptr;
  std::map<std::string, int> completed;  // successful completions per node ID
};

RunState* g_run = nullptr;  // the run being ticked (the harness is single-threaded)

// The outcome of a node instance's next completion, from its pattern.
class Outcomes
{
public:
  bool next(const std::string& id)
  {
    if(!g_run || !g_run->spec)
      return true;
    auto it = g_run->spec->patterns.find(id);
    if(it == g_run->spec->patterns.end() || it->second.empty())
      return true;
    const std::string& pattern = it->second;
    const char c = pattern[count_++ % pattern.size()];
    return c == 'S';
  }

private:
  size_t count_ = 0;
};

// -- ports as BT.CPP reads and writes them -----------------------------------------------

const BT::NodeConfig& cfg(const BT::TreeNode& node)
{
  return node.config();
}

template <typename T>
void readTyped(BT::TreeNode& node, const std::string& name)
{
  auto value = node.getInput<T>(name);
  if(!value)
  {
    throw BT::RuntimeError("[", node.fullPath(), "] input port [", name, "]: ", value.error());
  }
}

template <typename T>
void writeTyped(BT::TreeNode& node, const std::string& name, const T& value)
{
  auto done = node.setOutput<T>(name, value);
  if(!done)
  {
    throw BT::RuntimeError("[", node.fullPath(), "] output port [", name, "]: ", done.error());
  }
}

void readUntyped(BT::TreeNode& node, const std::string& name, const std::string& remap)
{
  auto key = BT::TreeNode::getRemappedKey(name, remap);
  if(!key)
    return;  // a literal: nothing to convert
  auto entry = cfg(node).blackboard->getEntry(std::string(key.value()));
  if(!entry || entry->value.empty())
  {
    throw BT::RuntimeError("[", node.fullPath(), "] input port [", name,
                           "]: blackboard entry [", std::string(key.value()),
                           "] has not been written");
  }
}

bool isWritten(const BT::TreeNode& node, const std::string& remap)
{
  BT::StringView stripped;
  if(!BT::TreeNode::isBlackboardPointer(remap, &stripped))
    return true;
  auto entry = cfg(node).blackboard->getEntry(std::string(stripped));
  return entry && !entry->value.empty();
}

// Read every input port the tree binds (written in the XML or by a model default).
void readInputs(BT::TreeNode& node, const std::vector<ModelPort>& ports)
{
  for(const auto& port : ports)
  {
    if(port.direction == BT::PortDirection::OUTPUT)
      continue;
    auto it = cfg(node).input_ports.find(port.name);
    if(it == cfg(node).input_ports.end())
      continue;  // unbound optional port
    if(port.has_default && it->second == port.default_value && !isWritten(node, it->second))
      continue;  // an optional port defaulting to an entry nobody wrote: the node's fallback
    switch(port.type)
    {
      case PortType::Any:
        readUntyped(node, port.name, it->second);
        break;
      case PortType::Int:
        readTyped<int>(node, port.name);
        break;
      case PortType::Unsigned:
        readTyped<unsigned>(node, port.name);
        break;
      case PortType::Long:
        readTyped<long>(node, port.name);
        break;
      case PortType::UnsignedLong:
        readTyped<unsigned long>(node, port.name);
        break;
      case PortType::Double:
        readTyped<double>(node, port.name);
        break;
      case PortType::Float:
        readTyped<float>(node, port.name);
        break;
      case PortType::Bool:
        readTyped<bool>(node, port.name);
        break;
      case PortType::String:
        readTyped<std::string>(node, port.name);
        break;
    }
  }
}

// Write every bound output port: a value of its type (a string for untyped ports).
void writeOutputs(BT::TreeNode& node, const std::vector<ModelPort>& ports)
{
  for(const auto& port : ports)
  {
    if(port.direction == BT::PortDirection::INPUT)
      continue;
    if(cfg(node).output_ports.count(port.name) == 0)
      continue;  // unbound optional port
    switch(port.type)
    {
      case PortType::Any:
      case PortType::String:
        writeTyped<std::string>(node, port.name, "written by " + node.registrationName());
        break;
      case PortType::Int:
        writeTyped<int>(node, port.name, 1);
        break;
      case PortType::Unsigned:
        writeTyped<unsigned>(node, port.name, 1u);
        break;
      case PortType::Long:
        writeTyped<long>(node, port.name, 1L);
        break;
      case PortType::UnsignedLong:
        writeTyped<unsigned long>(node, port.name, 1UL);
        break;
      case PortType::Double:
        writeTyped<double>(node, port.name, 0.5);
        break;
      case PortType::Float:
        writeTyped<float>(node, port.name, 0.5f);
        break;
      case PortType::Bool:
        writeTyped<bool>(node, port.name, true);
        break;
    }
  }
}

BT::NodeStatus finish(BT::TreeNode& node, const std::vector<ModelPort>& ports, Outcomes& outcomes)
{
  readInputs(node, ports);
  if(!outcomes.next(node.registrationName()))
  {
    return BT::NodeStatus::FAILURE;
  }
  writeOutputs(node, ports);
  if(g_run)
    g_run->completed[node.registrationName()]++;
  return BT::NodeStatus::SUCCESS;
}

// -- stand-ins ---------------------------------------------------------------------------

class StandInAction : public BT::StatefulActionNode
{
public:
  StandInAction(const std::string& name, const BT::NodeConfig& config,
                const std::vector<ModelPort>* ports)
    : BT::StatefulActionNode(name, config), ports_(ports)
  {}

  BT::NodeStatus onStart() override
  {
    readInputs(*this, *ports_);
    return BT::NodeStatus::RUNNING;
  }
  BT::NodeStatus onRunning() override
  {
    return finish(*this, *ports_, outcomes_);
  }
  void onHalted() override
  {}

private:
  const std::vector<ModelPort>* ports_;
  Outcomes outcomes_;
};

class StandInCondition : public BT::ConditionNode
{
public:
  StandInCondition(const std::string& name, const BT::NodeConfig& config,
                   const std::vector<ModelPort>* ports)
    : BT::ConditionNode(name, config), ports_(ports)
  {}

  BT::NodeStatus tick() override
  {
    return finish(*this, *ports_, outcomes_);
  }

private:
  const std::vector<ModelPort>* ports_;
  Outcomes outcomes_;
};

int intPort(BT::TreeNode& node, const std::string& name)
{
  auto value = node.getInput<int>(name);
  if(!value)
  {
    throw BT::RuntimeError("[", node.fullPath(), "] input port [", name, "]: ", value.error());
  }
  return value.value();
}

void expectChildren(const BT::ControlNode& node, size_t lo, size_t hi)
{
  const size_t n = node.childrenCount();
  if(n < lo || n > hi)
  {
    throw BT::RuntimeError("[", node.fullPath(), "] ", node.registrationName(), " has ",
                           std::to_string(n), " children");
  }
}

// Nav2's RecoveryNode, as digsite runs it: main child; on failure the recovery child, then
// the main child again, at most number_of_retries times; a failed recovery fails the node.
class RecoveryStandIn : public BT::ControlNode
{
public:
  RecoveryStandIn(const std::string& name, const BT::NodeConfig& config)
    : BT::ControlNode(name, config)
  {}

  BT::NodeStatus tick() override
  {
    expectChildren(*this, 2, 2);
    const int retries = intPort(*this, "number_of_retries");
    setStatus(BT::NodeStatus::RUNNING);
    while(true)
    {
      if(!in_recovery_)
      {
        const auto status = children_nodes_[0]->executeTick();
        if(status == BT::NodeStatus::RUNNING)
          return status;
        if(status == BT::NodeStatus::SUCCESS)
          return done(status);
        haltChild(0);
        if(retries_ >= retries)
          return done(BT::NodeStatus::FAILURE);
        in_recovery_ = true;
      }
      const auto status = children_nodes_[1]->executeTick();
      if(status == BT::NodeStatus::RUNNING)
        return status;
      if(status == BT::NodeStatus::FAILURE)
        return done(status);
      haltChild(1);
      retries_++;
      in_recovery_ = false;
    }
  }
  void halt() override
  {
    retries_ = 0;
    in_recovery_ = false;
    ControlNode::halt();
  }

private:
  BT::NodeStatus done(BT::NodeStatus status)
  {
    resetChildren();
    retries_ = 0;
    in_recovery_ = false;
    return status;
  }
  int retries_ = 0;
  bool in_recovery_ = false;
};

// digsite's PauseUnless: conditions..., work. While every condition holds, tick the work;
// otherwise leave the work paused (RUNNING, not ticked); more than max_pauses pauses fail.
class PauseUnlessStandIn : public BT::ControlNode
{
public:
  PauseUnlessStandIn(const std::string& name, const BT::NodeConfig& config)
    : BT::ControlNode(name, config)
  {}

  BT::NodeStatus tick() override
  {
    expectChildren(*this, 2, 1000);
    const int max_pauses = intPort(*this, "max_pauses");
    intPort(*this, "max_pause_msec");  // read and typed; the stand-ins never pause for long
    setStatus(BT::NodeStatus::RUNNING);
    const size_t work = childrenCount() - 1;
    for(size_t i = 0; i < work; i++)
    {
      const auto status = children_nodes_[i]->executeTick();
      if(status != BT::NodeStatus::SUCCESS)
      {
        if(!paused_)
        {
          paused_ = true;
          pauses_++;
          if(max_pauses >= 0 && pauses_ > max_pauses)
            return done(BT::NodeStatus::FAILURE);
        }
        return BT::NodeStatus::RUNNING;
      }
    }
    paused_ = false;
    const auto status = children_nodes_[work]->executeTick();
    return status == BT::NodeStatus::RUNNING ? status : done(status);
  }
  void halt() override
  {
    pauses_ = 0;
    paused_ = false;
    ControlNode::halt();
  }

private:
  BT::NodeStatus done(BT::NodeStatus status)
  {
    resetChildren();
    pauses_ = 0;
    paused_ = false;
    return status;
  }
  int pauses_ = 0;
  bool paused_ = false;
};

// digsite's RepeatUntil: condition, body. SUCCESS once the condition holds; else run the body
// and check again, at most max_cycles bodies (-1: any); the next body starts on the next tick.
class RepeatUntilStandIn : public BT::ControlNode
{
public:
  RepeatUntilStandIn(const std::string& name, const BT::NodeConfig& config)
    : BT::ControlNode(name, config)
  {}

  BT::NodeStatus tick() override
  {
    expectChildren(*this, 2, 2);
    const int max_cycles = intPort(*this, "max_cycles");
    setStatus(BT::NodeStatus::RUNNING);
    if(!in_body_)
    {
      auto status = check(max_cycles);
      if(status != BT::NodeStatus::IDLE)
        return status;
    }
    const auto status = children_nodes_[1]->executeTick();
    if(status == BT::NodeStatus::RUNNING)
      return status;
    if(status == BT::NodeStatus::FAILURE)
      return done(status);
    haltChild(1);
    cycles_++;
    in_body_ = false;
    const auto after = check(max_cycles);
    return after != BT::NodeStatus::IDLE ? after : BT::NodeStatus::RUNNING;
  }
  void halt() override
  {
    cycles_ = 0;
    in_body_ = false;
    ControlNode::halt();
  }

private:
  // SUCCESS/FAILURE/RUNNING to return now, or IDLE: go on with the body.
  BT::NodeStatus check(int max_cycles)
  {
    const auto status = children_nodes_[0]->executeTick();
    if(status == BT::NodeStatus::RUNNING)
      return status;
    haltChild(0);
    if(status != BT::NodeStatus::FAILURE)
      return done(status);
    if(max_cycles >= 0 && cycles_ >= max_cycles)
      return done(BT::NodeStatus::FAILURE);
    in_body_ = true;
    return BT::NodeStatus::IDLE;
  }
  BT::NodeStatus done(BT::NodeStatus status)
  {
    resetChildren();
    cycles_ = 0;
    in_body_ = false;
    return status;
  }
  int cycles_ = 0;
  bool in_body_ = false;
};

// Any other Control of the model: a Sequence (with memory).
class SequenceStandIn : public BT::ControlNode
{
public:
  SequenceStandIn(const std::string& name, const BT::NodeConfig& config,
                  const std::vector<ModelPort>* ports)
    : BT::ControlNode(name, config), ports_(ports)
  {}

  BT::NodeStatus tick() override
  {
    readInputs(*this, *ports_);
    setStatus(BT::NodeStatus::RUNNING);
    while(current_ < childrenCount())
    {
      const auto status = children_nodes_[current_]->executeTick();
      if(status == BT::NodeStatus::RUNNING)
        return status;
      if(status == BT::NodeStatus::FAILURE)
      {
        resetChildren();
        current_ = 0;
        return status;
      }
      current_++;
    }
    resetChildren();
    current_ = 0;
    return BT::NodeStatus::SUCCESS;
  }
  void halt() override
  {
    current_ = 0;
    ControlNode::halt();
  }

private:
  const std::vector<ModelPort>* ports_;
  size_t current_ = 0;
};

// Any Decorator of the model: the child's status.
class PassThroughStandIn : public BT::DecoratorNode
{
public:
  PassThroughStandIn(const std::string& name, const BT::NodeConfig& config,
                     const std::vector<ModelPort>* ports)
    : BT::DecoratorNode(name, config), ports_(ports)
  {}

  BT::NodeStatus tick() override
  {
    readInputs(*this, *ports_);
    setStatus(BT::NodeStatus::RUNNING);
    const auto status = child()->executeTick();
    if(status != BT::NodeStatus::RUNNING)
      resetChild();
    return status;
  }

private:
  const std::vector<ModelPort>* ports_;
};

void registerModel(BT::BehaviorTreeFactory& factory, const std::vector<ModelNode>& nodes)
{
  for(const auto& node : nodes)
  {
    if(factory.builtinNodes().count(node.id))
    {
      throw std::runtime_error("the model declares [" + node.id +
                               "], a builtin node of BehaviorTree.CPP " DIGSITE_BTCPP_VERSION);
    }
    BT::TreeNodeManifest manifest;
    manifest.type = node.kind;
    manifest.registration_ID = node.id;
    for(const auto& port : node.ports)
    {
      manifest.ports.insert({ port.name, portInfo(port) });
    }
    const std::vector<ModelPort>* ports = &node.ports;
    BT::NodeBuilder builder;
    const std::string& id = node.id;
    switch(node.kind)
    {
      case BT::NodeType::ACTION:
        builder = [ports](const std::string& name, const BT::NodeConfig& config) {
          return std::make_unique<StandInAction>(name, config, ports);
        };
        break;
      case BT::NodeType::CONDITION:
        builder = [ports](const std::string& name, const BT::NodeConfig& config) {
          return std::make_unique<StandInCondition>(name, config, ports);
        };
        break;
      case BT::NodeType::CONTROL:
        if(id == "RecoveryNode")
          builder = [](const std::string& name, const BT::NodeConfig& config) {
            return std::make_unique<RecoveryStandIn>(name, config);
          };
        else if(id == "PauseUnless")
          builder = [](const std::string& name, const BT::NodeConfig& config) {
            return std::make_unique<PauseUnlessStandIn>(name, config);
          };
        else if(id == "RepeatUntil")
          builder = [](const std::string& name, const BT::NodeConfig& config) {
            return std::make_unique<RepeatUntilStandIn>(name, config);
          };
        else
          builder = [ports](const std::string& name, const BT::NodeConfig& config) {
            return std::make_unique<SequenceStandIn>(name, config, ports);
          };
        break;
      default:
        builder = [ports](const std::string& name, const BT::NodeConfig& config) {
          return std::make_unique<PassThroughStandIn>(name, config, ports);
        };
    }
    factory.registerBuilder(manifest, builder);
  }
}

// -- the 4.9.1 rule ----------------------------------------------------------------------

bool isIntegerLiteral(const std::string& text)
{
  static const std::regex integer(R"(^\s*[-+]?[0-9]+\s*$)");
  return std::regex_match(text, integer);
}

bool isNumericLiteral(const std::string& text)
{
  static const std::regex number(R"(^\s*[-+]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?\s*$)");
  return std::regex_match(text, number);
}

// Before the first tick the only values in any blackboard are SubTree literals (written or from
// a SubTree model's default), stored by 4.8.x as strings. 4.9.1+ types a numeric one as int.
std::vector<std::string> subtreeLiteralViolations(const BT::Tree& tree)
{
  std::vector<std::string> found;
  tree.applyVisitor([&](const BT::TreeNode* node) {
    const auto* manifest = node->config().manifest;
    if(!manifest || node->type() == BT::NodeType::SUBTREE)
      return;
    std::map<std::string, std::string> remaps(node->config().input_ports.begin(),
                                              node->config().input_ports.end());
    remaps.insert(node->config().output_ports.begin(), node->config().output_ports.end());
    for(const auto& [port_name, remap] : remaps)
    {
      auto key = BT::TreeNode::getRemappedKey(port_name, remap);
      auto info = manifest->ports.find(port_name);
      if(!key || info == manifest->ports.end())
        continue;
      auto entry = node->config().blackboard->getEntry(std::string(key.value()));
      if(!entry || entry->value.empty() || !entry->value.isString())
        continue;
      const auto text = entry->value.cast<std::string>();
      if(!isNumericLiteral(text) || !info->second.isStronglyTyped())
        continue;
      if(isIntegerLiteral(text) && info->second.type() == typeid(int))
        continue;
      found.push_back("[" + node->fullPath() + "] port [" + port_name + "] (" +
                      BT::demangle(info->second.type()) + ") reads the SubTree literal \"" +
                      text + "\" through {" + std::string(key.value()) +
                      "}: BT.CPP 4.9.1+ types it int and refuses the tree");
    }
  });
  return found;
}

// -- running a file ----------------------------------------------------------------------

struct RunResult
{
  std::string name;
  std::string status;
  int ticks = 0;
  std::map<std::string, int> completed;
};

struct FileResult
{
  std::string file;
  bool loaded = false;
  bool ticked = false;
  std::string error;
  std::vector<RunResult> runs;
  std::vector<std::string> violations;
};

std::string statusName(BT::NodeStatus status)
{
  return BT::toStr(status, false);
}

RunResult tickRun(BT::Tree& tree, const RunSpec& spec, int max_ticks)
{
  RunState state;
  state.spec = &spec;
  g_run = &state;
  RunResult result;
  result.name = spec.name;
  BT::NodeStatus status = BT::NodeStatus::RUNNING;
  try
  {
    while(status == BT::NodeStatus::RUNNING && result.ticks < max_ticks)
    {
      status = tree.tickExactlyOnce();
      result.ticks++;
    }
  }
  catch(...)
  {
    g_run = nullptr;
    tree.haltTree();
    throw;
  }
  tree.haltTree();
  g_run = nullptr;
  result.status = statusName(status);
  result.completed = state.completed;
  return result;
}

template <typename MakeTree>
void loadAndTick(FileResult& out, MakeTree make_tree, const std::vector<RunSpec>& runs,
                 int max_ticks)
{
  try
  {
    auto tree = make_tree();
    out.violations = subtreeLiteralViolations(tree);
    out.loaded = out.violations.empty();
    if(!out.loaded)
    {
      out.error = "BT.CPP 4.9.1+ would refuse it: " + out.violations.front();
      if(out.violations.size() > 1)
        out.error += " (and " + std::to_string(out.violations.size() - 1) + " more)";
    }
  }
  catch(const std::exception& exc)
  {
    out.error = std::string("load: ") + exc.what();
    return;
  }
  bool ticked = true;
  for(const auto& spec : runs)
  {
    try
    {
      auto tree = make_tree();  // a fresh tree (and blackboard) per run
      auto result = tickRun(tree, spec, max_ticks);
      if(result.status != "SUCCESS")
      {
        ticked = false;
        if(out.error.empty())
          out.error = "run " + spec.name + ": " + result.status + " after " +
                      std::to_string(result.ticks) + " ticks (expected SUCCESS)";
      }
      out.runs.push_back(result);
    }
    catch(const std::exception& exc)
    {
      ticked = false;
      if(out.error.empty())
        out.error = "run " + spec.name + ": " + exc.what();
      out.runs.push_back({ spec.name, "EXCEPTION", 0, {} });
    }
  }
  out.ticked = ticked;
}

std::string xmlAttr(const std::string& text)
{
  std::string out;
  for(char c : text)
  {
    switch(c)
    {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string literalFor(const ModelPort& port)
{
  switch(port.type)
  {
    case PortType::Double:
    case PortType::Float:
      return "0.5";
    case PortType::Bool:
      return "true";
    case PortType::Any:
    case PortType::String:
      return "text";
    default:
      return "1";
  }
}

// One instance of every model node, each port at its default or bound: inputs without a
// default get a typed literal, outputs without a default `{=}`.
std::string modelSmokeTree(const std::vector<ModelNode>& nodes)
{
  std::ostringstream xml;
  xml << "<root BTCPP_format=\"4\"><BehaviorTree ID=\"EveryModelNode\"><Sequence>";
  for(const auto& node : nodes)
  {
    xml << "<" << node.id;
    for(const auto& port : node.ports)
    {
      if(port.has_default)
        continue;
      const bool out = port.direction != BT::PortDirection::INPUT;
      xml << " " << port.name << "=\"" << xmlAttr(out ? "{=}" : literalFor(port)) << "\"";
    }
    if(node.kind == BT::NodeType::CONTROL)
      xml << "><AlwaysSuccess/><AlwaysSuccess/></" << node.id << ">";
    else if(node.kind == BT::NodeType::DECORATOR)
      xml << "><AlwaysSuccess/></" << node.id << ">";
    else
      xml << "/>";
  }
  xml << "</Sequence></BehaviorTree></root>";
  return xml.str();
}

// -- JSON --------------------------------------------------------------------------------

std::string json(const std::string& text)
{
  std::string out = "\"";
  for(unsigned char c : text)
  {
    switch(c)
    {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if(c < 0x20)
        {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        }
        else
          out += static_cast<char>(c);
    }
  }
  return out + "\"";
}

std::string toJson(const FileResult& r)
{
  std::ostringstream s;
  s << "{\"file\": " << json(r.file) << ", \"loaded\": " << (r.loaded ? "true" : "false")
    << ", \"ticked\": " << (r.ticked ? "true" : "false") << ", \"error\": "
    << (r.error.empty() ? "null" : json(r.error)) << ", \"btcpp\": "
    << json(DIGSITE_BTCPP_VERSION) << ", \"runs\": [";
  for(size_t i = 0; i < r.runs.size(); i++)
  {
    const auto& run = r.runs[i];
    s << (i ? ", " : "") << "{\"name\": " << json(run.name) << ", \"status\": "
      << json(run.status) << ", \"ticks\": " << run.ticks << ", \"completed\": {";
    size_t j = 0;
    for(const auto& [id, n] : run.completed)
      s << (j++ ? ", " : "") << json(id) << ": " << n;
    s << "}}";
  }
  s << "], \"violations\": [";
  for(size_t i = 0; i < r.violations.size(); i++)
    s << (i ? ", " : "") << json(r.violations[i]);
  s << "]}";
  return s.str();
}

// -- main --------------------------------------------------------------------------------

RunSpec parseRun(const std::string& arg)
{
  RunSpec spec;
  const auto colon = arg.find(':');
  spec.name = arg.substr(0, colon);
  if(spec.name.empty())
    throw std::invalid_argument("--run needs a name: --run NAME[:ID=PATTERN,...]");
  if(colon == std::string::npos)
    return spec;
  std::stringstream rest(arg.substr(colon + 1));
  std::string item;
  while(std::getline(rest, item, ','))
  {
    const auto eq = item.find('=');
    const std::string id = item.substr(0, eq);
    const std::string pattern = eq == std::string::npos ? "" : item.substr(eq + 1);
    if(id.empty() || pattern.empty() ||
       pattern.find_first_not_of("SF") != std::string::npos)
    {
      throw std::invalid_argument("--run " + arg + ": '" + item +
                                  "' is not ID=PATTERN with a PATTERN of S and F letters");
    }
    spec.patterns[id] = pattern;
  }
  return spec;
}

int usage(const std::string& why)
{
  std::cerr << "btcpp-conformance: " << why << "\n"
            << "usage: btcpp-conformance --nodes-model MODEL.xml [--run "
               "NAME[:ID=PATTERN,...]]... [--max-ticks N] FILE...\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv)
{
  std::string model_path;
  std::vector<RunSpec> runs;
  std::vector<std::string> files;
  int max_ticks = 100000;
  try
  {
    for(int i = 1; i < argc; i++)
    {
      const std::string arg = argv[i];
      auto value = [&]() -> std::string {
        if(i + 1 >= argc)
          throw std::invalid_argument(arg + " needs a value");
        return argv[++i];
      };
      if(arg == "--nodes-model")
        model_path = value();
      else if(arg == "--run")
        runs.push_back(parseRun(value()));
      else if(arg == "--max-ticks")
        max_ticks = std::stoi(value());
      else if(!arg.empty() && arg[0] == '-')
        throw std::invalid_argument("unknown option " + arg);
      else
        files.push_back(arg);
    }
  }
  catch(const std::exception& exc)
  {
    return usage(exc.what());
  }
  if(model_path.empty())
    return usage("--nodes-model is required");
  if(runs.empty())
    runs.push_back(RunSpec{ "succeed", {} });

  std::vector<ModelNode> model;
  FileResult model_result;
  model_result.file = model_path;
  BT::BehaviorTreeFactory factory;
  try
  {
    model = readNodesModel(model_path);
    registerModel(factory, model);
    // BT.CPP reads the file as it reads any tree file (it holds no tree to run).
    BT::BehaviorTreeFactory reader;
    reader.registerBehaviorTreeFromFile(model_path);
  }
  catch(const std::exception& exc)
  {
    model_result.error = std::string("load: ") + exc.what();
    std::cout << toJson(model_result) << std::endl;
    return 1;
  }
  const std::string smoke = modelSmokeTree(model);
  loadAndTick(
      model_result, [&] { return factory.createTreeFromText(smoke); },
      { RunSpec{ "every-model-node", {} } }, max_ticks);
  std::cout << toJson(model_result) << std::endl;
  bool all_ok = model_result.loaded && model_result.ticked;

  for(const auto& file : files)
  {
    FileResult result;
    result.file = file;
    loadAndTick(
        result, [&] { return factory.createTreeFromFile(file); }, runs, max_ticks);
    std::cout << toJson(result) << std::endl;
    all_ok = all_ok && result.loaded && result.ticked;
  }
  return all_ok ? 0 : 1;
}
