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
// model.{h,cpp} read the nodes model, standins.{h,cpp} hold the stand-ins; this file the rule,
// the runs and the output.
//
// Output: one JSON object per line and file: file, loaded, ticked, error, btcpp, runs (name,
// status, ticks, completed: successful completions per node ID), violations (the 4.9.1 rule).
// Exit status 0 when every file loaded and ticked, 1 otherwise, 2 for bad arguments.


#include "model.h"
#include "standins.h"

#include <behaviortree_cpp/bt_factory.h>

#include <cstdio>
#include <iostream>
#include <map>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

using namespace conformance;

namespace
{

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
      // An integer is typed int; a decimal one is typed as a number too, not as text (only an
      // untyped port is sure to take it in every version).
      const std::string why = isIntegerLiteral(text) ?
                                  "BT.CPP 4.9.1+ types it int and refuses the tree" :
                                  "BT.CPP 4.9.1+ types numeric SubTree literals as numbers, "
                                  "not text; only an untyped port takes it in every version";
      found.push_back("[" + node->fullPath() + "] port [" + port_name + "] (" +
                      BT::demangle(info->second.type()) + ") reads the SubTree literal \"" +
                      text + "\" through {" + std::string(key.value()) + "}: " + why);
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
      out.error = "breaks the BT.CPP 4.9.1+ SubTree-literal rule: " + out.violations.front();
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
