// Flag values as numbers, for every front end that reads `--name value` (the CLI's Args, the
// bench kinds' own flags).
#pragma once

#include <string>

namespace srpose {

// `text` as a whole decimal int; throws UsageError "--<flag> <text>: expected an integer".
int ParseFlagInt(const std::string& flag, const std::string& text);

}  // namespace srpose
