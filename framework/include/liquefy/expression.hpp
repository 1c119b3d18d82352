#pragma once
// Small arithmetic and logical expressions for matrix files: `where = gamma >= 0.15`,
// `equals = exp(-contact.gamma * pi / (2 * sqrt(contact.kn / collision.m_eff_kg)))`.
//
// Grammar (usual precedence, left-associative except ^):
//   expr    := or ;  or := and (("or" | "||") and)* ;  and := cmp (("and" | "&&") cmp)*
//   cmp     := sum (("<" | "<=" | ">" | ">=" | "==" | "!=") sum)?
//   sum     := prod (("+" | "-") prod)* ;  prod := unary (("*" | "/") unary)*
//   unary   := ("-" | "not" | "!") unary | power ;  power := atom ("^" unary)?
//   atom    := number | "string" | name | name "(" expr ("," expr)* ")" | "(" expr ")"
// Names are letters, digits, '_' and inner '.' (driver.gamma, front.measured.u_front_m_per_s);
// `pi` is a constant; functions: abs sqrt exp log log10 pow min max. Values are numbers or
// strings; strings compare with == and !=; a comparison is 1 or 0.
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace liquefy {

using ExprValue = std::variant<double, std::string>;

class Expression {
 public:
  Expression() = default;
  // Throws liquefy::Error "<where>: <text>: <what is wrong> at column N".
  static Expression parse(const std::string& text, const std::string& where);

  // Looks a name up; nullopt = unknown (an error naming the expression).
  using Lookup = std::function<std::optional<ExprValue>(const std::string& name)>;
  ExprValue evaluate(const Lookup& lookup) const;
  double number(const Lookup& lookup) const;  // fails on a string result
  bool truth(const Lookup& lookup) const;     // number != 0

  const std::string& text() const { return text_; }
  const std::string& where() const { return where_; }
  bool empty() const { return !root_; }
  // Every variable name the expression reads.
  std::vector<std::string> names() const;

  struct Node;

 private:
  std::string text_, where_;
  std::shared_ptr<const Node> root_;
};

std::string to_string(const ExprValue& v);

}  // namespace liquefy
