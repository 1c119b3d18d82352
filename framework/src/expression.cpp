#include "liquefy/expression.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <set>

#include "liquefy/error.hpp"

namespace liquefy {

struct Expression::Node {
  enum Kind { Number, String, Name, Call, Unary, Binary } kind = Number;
  double number = 0;
  std::string text;  // string literal, name, function or operator
  std::vector<std::shared_ptr<const Node>> args;
};

namespace {

using NodeP = std::shared_ptr<const Expression::Node>;
using Node = Expression::Node;

class Parser {
 public:
  Parser(const std::string& text, const std::string& where) : s_(text), where_(where) {}

  // Bounds (a matrix expression is a line; a parser and evaluator that recurse must not run out
  // of stack on a hostile one): its length, and how deep brackets and unary operators nest.
  static constexpr std::size_t kMaxLength = 4096;
  static constexpr int kMaxDepth = 64;
  static constexpr int kMaxOperators = 512;

  NodeP parse() {
    if (s_.size() > kMaxLength)
      throw Error(where_ + ": an expression of " + std::to_string(s_.size()) + " characters, more than " +
                  std::to_string(kMaxLength));
    NodeP n = parse_or();
    skip();
    if (i_ != s_.size()) fail("unexpected '" + s_.substr(i_, 1) + "'");
    return n;
  }

 private:
  [[noreturn]] void fail(const std::string& why) const {
    throw Error(where_ + ": '" + s_ + "': " + why + " at column " + std::to_string(i_ + 1));
  }
  void skip() {
    while (i_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[i_]))) ++i_;
  }
  bool word_at(const std::string& w) {
    skip();
    if (s_.compare(i_, w.size(), w) != 0) return false;
    const std::size_t e = i_ + w.size();
    if (std::isalpha(static_cast<unsigned char>(w[0])) && e < s_.size() &&
        (std::isalnum(static_cast<unsigned char>(s_[e])) || s_[e] == '_' || s_[e] == '.'))
      return false;
    return true;
  }
  bool eat(const std::string& w) {
    if (!word_at(w)) return false;
    i_ += w.size();
    return true;
  }
  NodeP make(Node::Kind k, std::string text, std::vector<NodeP> args) {
    // (the evaluator recurses once per operator: a chain of them is as deep as nested brackets)
    if (++operators_ > kMaxOperators)
      fail("more than " + std::to_string(kMaxOperators) + " operators and calls in one expression");
    auto n = std::make_shared<Node>();
    n->kind = k;
    n->text = std::move(text);
    n->args = std::move(args);
    return n;
  }
  NodeP parse_or() {
    NodeP l = parse_and();
    while (eat("||") || eat("or")) l = make(Node::Binary, "or", {l, parse_and()});
    return l;
  }
  NodeP parse_and() {
    NodeP l = parse_cmp();
    while (eat("&&") || eat("and")) l = make(Node::Binary, "and", {l, parse_cmp()});
    return l;
  }
  NodeP parse_cmp() {
    NodeP l = parse_sum();
    for (const char* op : {"<=", ">=", "==", "!=", "<", ">"})
      if (eat(op)) return make(Node::Binary, op, {l, parse_sum()});
    return l;
  }
  NodeP parse_sum() {
    NodeP l = parse_prod();
    for (;;) {
      if (eat("+")) l = make(Node::Binary, "+", {l, parse_prod()});
      else if (eat("-")) l = make(Node::Binary, "-", {l, parse_prod()});
      else return l;
    }
  }
  NodeP parse_prod() {
    NodeP l = parse_unary();
    for (;;) {
      if (eat("*")) l = make(Node::Binary, "*", {l, parse_unary()});
      else if (eat("/")) l = make(Node::Binary, "/", {l, parse_unary()});
      else return l;
    }
  }
  NodeP parse_unary() {
    struct Deeper {
      int& d;
      explicit Deeper(int& x) : d(x) { ++d; }
      ~Deeper() { --d; }
    } deeper(depth_);
    if (depth_ > kMaxDepth) fail("brackets and unary operators nested more than " + std::to_string(kMaxDepth) + " deep");
    if (eat("-")) return make(Node::Unary, "-", {parse_unary()});
    if (eat("not") || (word_at("!") && !word_at("!=") && eat("!")))
      return make(Node::Unary, "not", {parse_unary()});
    NodeP a = parse_atom();
    if (eat("^")) return make(Node::Binary, "^", {a, parse_unary()});
    return a;
  }
  NodeP parse_atom() {
    skip();
    if (i_ >= s_.size()) fail("expression ends too early");
    const char c = s_[i_];
    if (c == '(') {
      ++i_;
      NodeP n = parse_or();
      if (!eat(")")) fail("missing ')'");
      return n;
    }
    if (c == '"' || c == '\'') {
      const std::size_t e = s_.find(c, i_ + 1);
      if (e == std::string::npos) fail("unterminated string");
      auto n = make(Node::String, s_.substr(i_ + 1, e - i_ - 1), {});
      i_ = e + 1;
      return n;
    }
    if (std::isdigit(static_cast<unsigned char>(c)) || c == '.') {
      const char* b = s_.c_str() + i_;
      char* e = nullptr;
      const double v = std::strtod(b, &e);
      if (e == b) fail("malformed number");
      i_ += static_cast<std::size_t>(e - b);
      auto n = std::make_shared<Node>();
      n->kind = Node::Number;
      n->number = v;
      return n;
    }
    if (std::isalpha(static_cast<unsigned char>(c)) || c == '_') {
      std::size_t e = i_;
      while (e < s_.size() && (std::isalnum(static_cast<unsigned char>(s_[e])) || s_[e] == '_' ||
                               (s_[e] == '.' && e + 1 < s_.size() &&
                                (std::isalnum(static_cast<unsigned char>(s_[e + 1])) ||
                                 s_[e + 1] == '_'))))
        ++e;
      std::string name = s_.substr(i_, e - i_);
      i_ = e;
      if (eat("(")) {
        static const std::set<std::string> fns = {"abs", "sqrt", "exp", "log",
                                                  "log10", "pow", "min", "max"};
        if (!fns.count(name))
          fail("unknown function '" + name + "' (abs sqrt exp log log10 pow min max)");
        std::vector<NodeP> args{parse_or()};
        while (eat(",")) args.push_back(parse_or());
        if (!eat(")")) fail("missing ')' after the arguments of " + name);
        const std::size_t want = name == "pow" ? 2 : (name == "min" || name == "max") ? 0 : 1;
        if ((want && args.size() != want) || (!want && args.size() < 2))
          fail(name + " takes " + (want ? std::to_string(want) : std::string("two or more")) +
               " arguments");
        return make(Node::Call, name, std::move(args));
      }
      if (name == "pi") {
        auto n = std::make_shared<Node>();
        n->kind = Node::Number;
        n->number = M_PI;
        return n;
      }
      return make(Node::Name, name, {});
    }
    fail("unexpected '" + std::string(1, c) + "'");
  }

  const std::string& s_;
  const std::string& where_;
  std::size_t i_ = 0;
  int depth_ = 0, operators_ = 0;
};

struct Evaluator {
  const Expression::Lookup& lookup;
  const std::string& text;
  const std::string& where;

  [[noreturn]] void fail(const std::string& why) const {
    throw Error(where + ": '" + text + "': " + why);
  }
  double num(const ExprValue& v, const std::string& what) const {
    if (const double* d = std::get_if<double>(&v)) return *d;
    fail(what + " needs a number, got the string \"" + std::get<std::string>(v) + "\"");
  }
  ExprValue eval(const Node& n) const {
    switch (n.kind) {
      case Node::Number: return n.number;
      case Node::String: return n.text;
      case Node::Name: {
        auto v = lookup(n.text);
        if (!v) fail("unknown name '" + n.text + "'");
        return *v;
      }
      case Node::Unary: {
        const double a = num(eval(*n.args[0]), n.text);
        return n.text == "-" ? -a : (a == 0 ? 1.0 : 0.0);
      }
      case Node::Call: {
        std::vector<double> a;
        for (const auto& x : n.args) a.push_back(num(eval(*x), n.text + "()"));
        if (n.text == "abs") return std::abs(a[0]);
        if (n.text == "sqrt") return std::sqrt(a[0]);
        if (n.text == "exp") return std::exp(a[0]);
        if (n.text == "log") return std::log(a[0]);
        if (n.text == "log10") return std::log10(a[0]);
        if (n.text == "pow") return std::pow(a[0], a[1]);
        double r = a[0];
        for (double x : a) r = n.text == "min" ? std::min(r, x) : std::max(r, x);
        return r;
      }
      case Node::Binary: break;
    }
    const std::string& op = n.text;
    if (op == "and" || op == "or") {
      const bool l = num(eval(*n.args[0]), op) != 0;
      if (op == "and" && !l) return 0.0;
      if (op == "or" && l) return 1.0;
      return num(eval(*n.args[1]), op) != 0 ? 1.0 : 0.0;
    }
    const ExprValue l = eval(*n.args[0]), r = eval(*n.args[1]);
    if (op == "==" || op == "!=") {
      if (l.index() != r.index())
        fail("cannot compare the number and the string in '" + to_string(l) + " " + op + " " +
             to_string(r) + "'");
      const bool eq = l == r;
      return (op == "==") == eq ? 1.0 : 0.0;
    }
    const double a = num(l, "'" + op + "'"), b = num(r, "'" + op + "'");
    if (op == "+") return a + b;
    if (op == "-") return a - b;
    if (op == "*") return a * b;
    if (op == "/") return a / b;
    if (op == "^") return std::pow(a, b);
    if (op == "<") return a < b ? 1.0 : 0.0;
    if (op == "<=") return a <= b ? 1.0 : 0.0;
    if (op == ">") return a > b ? 1.0 : 0.0;
    return a >= b ? 1.0 : 0.0;
  }
};

void collect(const Node& n, std::vector<std::string>& out) {
  if (n.kind == Node::Name &&
      std::find(out.begin(), out.end(), n.text) == out.end())
    out.push_back(n.text);
  for (const auto& a : n.args) collect(*a, out);
}

}  // namespace

Expression Expression::parse(const std::string& text, const std::string& where) {
  Expression e;
  e.text_ = text;
  e.where_ = where;
  if (text.find_first_not_of(" \t") == std::string::npos)
    throw Error(where + ": empty expression");
  e.root_ = Parser(e.text_, where).parse();
  return e;
}

ExprValue Expression::evaluate(const Lookup& lookup) const {
  if (!root_) throw Error(where_ + ": empty expression");
  return Evaluator{lookup, text_, where_}.eval(*root_);
}

double Expression::number(const Lookup& lookup) const {
  ExprValue v = evaluate(lookup);
  if (const double* d = std::get_if<double>(&v)) return *d;
  throw Error(where_ + ": '" + text_ + "' gives the string \"" + std::get<std::string>(v) +
              "\" where a number is expected");
}

bool Expression::truth(const Lookup& lookup) const { return number(lookup) != 0.0; }

std::vector<std::string> Expression::names() const {
  std::vector<std::string> out;
  if (root_) collect(*root_, out);
  return out;
}

std::string to_string(const ExprValue& v) {
  if (const double* d = std::get_if<double>(&v)) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", *d);
    return buf;
  }
  return "\"" + std::get<std::string>(v) + "\"";
}

}  // namespace liquefy
