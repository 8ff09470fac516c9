// "Did you mean": the nearest of a set of names to one that is not among them, for the messages
// that refuse an unknown command, option, model or channel.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace crossid {

/// The candidate nearest to `word` when it is near enough to be what was meant: equal but for case,
/// or within an edit distance (insertions, deletions, substitutions, a swap of two neighbours) of a
/// third of its length, at least 1 and at most 3; the first of the nearest, or "" when none is.
std::string NearestName(std::string_view word, const std::vector<std::string>& candidates);

/// " (did you mean NAME?)" for NearestName's answer, "" when there is none: appended to a message.
std::string DidYouMean(std::string_view word, const std::vector<std::string>& candidates);

}  // namespace crossid
