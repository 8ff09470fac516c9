// The man page (crossid --man) and the bash and zsh completions (crossid --completion bash|zsh),
// generated from the command table.
#pragma once

#include <string>
#include <string_view>

#include "cli.h"

namespace crossid::cli {

std::string ManPage(std::string_view version);
std::string BashCompletion();
std::string ZshCompletion();

}  // namespace crossid::cli
