#pragma once
/// @file both_at_once.h
/// Two independent reads at once, on two cores: a pair of landmark tables or meshes that
/// each take a while to read (docs/performance.md).

#include <exception>
#include <future>
#include <optional>
#include <type_traits>
#include <utility>

namespace osteoscale {

/// @p first() on a thread of its own while @p second() runs on this one, and both
/// results. Where both throw, @p first's error is the one thrown, as if they had run in
/// turn.
template <typename First, typename Second>
std::pair<std::invoke_result_t<First>, std::invoke_result_t<Second>> bothAtOnce(First first, Second second) {
  std::future<std::invoke_result_t<First>> first_result = std::async(std::launch::async, std::move(first));
  std::optional<std::invoke_result_t<Second>> second_result;
  std::exception_ptr second_error;
  try {
    second_result.emplace(second());
  } catch (...) {
    second_error = std::current_exception();
  }
  std::invoke_result_t<First> first_value = first_result.get();
  if (second_error) std::rethrow_exception(second_error);
  return {std::move(first_value), std::move(*second_result)};
}

}  // namespace osteoscale
