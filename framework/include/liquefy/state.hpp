#pragma once
// Checkpoint state: what a plugin writes so that a resumed run continues bit for bit
// (docs/plugin-guide.md, "Checkpoints"). One function lists the fields, for both directions:
//
//   template <class A, class Self> static void fields(A& a, Self& s) { a(s.phi0_, s.samples_); }
//   void save_state(StateOut& o) override { fields(o, *this); }
//   void load_state(StateIn& in) override { fields(in, *this); }   (or restore/resume)
//
// Values: arithmetic types and enums, std::string, std::vector, std::deque, std::optional,
// std::pair, trivially copyable structs without pointers (raw bytes: give them no padding), and
// any type T with a free function `template <class A, class S> void state_fields(A&, S&)`
// found by argument-dependent lookup (S is T or const T). Doubles are stored as their bits.
#include <cstdint>
#include <cstring>
#include <deque>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "liquefy/error.hpp"

namespace liquefy {

namespace state_detail {
template <class T>
inline constexpr bool raw = (std::is_arithmetic_v<T> || std::is_enum_v<T> ||
                             (std::is_trivially_copyable_v<T> && std::is_class_v<T>)) &&
                            !std::is_pointer_v<T> && !std::is_same_v<T, bool>;
}  // namespace state_detail

class StateOut {
 public:
  template <class... T>
  StateOut& operator()(const T&... v) {
    (put(v), ...);
    return *this;
  }
  const std::string& bytes() const { return buf_; }
  std::string& bytes() { return buf_; }

 private:
  std::string buf_;
  void raw(const void* p, std::size_t n) {
    if (n > 0) buf_.append(static_cast<const char*>(p), n);  // (an empty vector's data() may be null)
  }
  void size(std::size_t n) {
    const auto v = static_cast<std::uint64_t>(n);
    raw(&v, sizeof v);
  }
  template <class T>
  void put(const T& v) {
    if constexpr (requires(StateOut& a, const T& t) { state_fields(a, t); }) {
      state_fields(*this, v);
    } else if constexpr (std::is_same_v<T, bool>) {
      const std::uint8_t b = v ? 1 : 0;
      raw(&b, 1);
    } else if constexpr (state_detail::raw<T>) {
      raw(&v, sizeof v);
    } else if constexpr (std::is_same_v<T, std::string>) {
      size(v.size());
      raw(v.data(), v.size());
    } else if constexpr (requires { typename T::value_type; typename T::allocator_type; }) {
      using E = typename T::value_type;
      size(v.size());
      if constexpr (std::is_same_v<T, std::vector<E>> && state_detail::raw<E>)
        raw(v.data(), v.size() * sizeof(E));
      else
        for (const auto& e : v) put(e);
    } else if constexpr (requires { v.has_value(); *v; }) {
      put(v.has_value());
      if (v) put(*v);
    } else if constexpr (requires { v.first; v.second; }) {
      put(v.first);
      put(v.second);
    } else {
      static_assert(sizeof(T) == 0, "StateOut: give this type a state_fields(A&, S&) function");
    }
  }
};

class StateIn {
 public:
  // `what` names the section and the file, for error messages ("[diagnostic.front] in RUN/...").
  StateIn(std::string_view bytes, std::string what) : data_(bytes), what_(std::move(what)) {}
  template <class... T>
  StateIn& operator()(T&... v) {
    (get(v), ...);
    return *this;
  }
  // Throws unless every byte was read: a section of another layout (another build) is refused.
  void finish() const {
    if (pos_ != data_.size())
      throw Error(what_ + ": the checkpoint holds " + std::to_string(data_.size() - pos_) +
                  " bytes more than this build reads (written by another version of the plugin?)");
  }
  // A value the saved state must agree with (a count, a layout): throws naming `name`.
  template <class T>
  void expect(const T& now, const char* name) {
    T saved{};
    get(saved);
    if (!(saved == now))
      throw Error(what_ + ": " + name + " differs from the checkpoint's (the scenario or the build changed)");
  }
  const std::string& what() const { return what_; }

 private:
  std::string_view data_;
  std::size_t pos_ = 0;
  std::string what_;
  void raw(void* p, std::size_t n) {
    if (n == 0) return;  // (an empty vector's data() may be null)
    if (n > data_.size() - pos_)
      throw Error(what_ + ": the checkpoint's state ends early (a truncated or foreign file)");
    std::memcpy(p, data_.data() + pos_, n);
    pos_ += n;
  }
  std::size_t size(std::size_t element) {
    std::uint64_t v = 0;
    raw(&v, sizeof v);
    if (element > 0 && v > (data_.size() - pos_) / element)
      throw Error(what_ + ": the checkpoint's state ends early (a truncated or foreign file)");
    return static_cast<std::size_t>(v);
  }
  template <class T>
  void get(T& v) {
    if constexpr (requires(StateIn& a, T& t) { state_fields(a, t); }) {
      state_fields(*this, v);
    } else if constexpr (std::is_same_v<T, bool>) {
      std::uint8_t b = 0;
      raw(&b, 1);
      v = b != 0;
    } else if constexpr (state_detail::raw<T>) {
      raw(&v, sizeof v);
    } else if constexpr (std::is_same_v<T, std::string>) {
      v.resize(size(1));
      raw(v.data(), v.size());
    } else if constexpr (requires { typename T::value_type; typename T::allocator_type; }) {
      using E = typename T::value_type;
      if constexpr (std::is_same_v<T, std::vector<E>> && state_detail::raw<E>) {
        v.resize(size(sizeof(E)));
        raw(v.data(), v.size() * sizeof(E));
      } else {
        const std::size_t n = size(1);
        v.clear();
        for (std::size_t k = 0; k < n; ++k) {
          E e{};
          get(e);
          v.push_back(std::move(e));
        }
      }
    } else if constexpr (requires { v.has_value(); v.emplace(); }) {
      bool has = false;
      get(has);
      if (!has) {
        v.reset();
      } else {
        v.emplace();
        get(*v);
      }
    } else if constexpr (requires { v.first; v.second; }) {
      get(v.first);
      get(v.second);
    } else {
      static_assert(sizeof(T) == 0, "StateIn: give this type a state_fields(A&, S&) function");
    }
  }
};

}  // namespace liquefy
