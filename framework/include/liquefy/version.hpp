#pragma once
// The build's identity: `liquefy --version` prints it and every summary.json records it.
namespace liquefy {
const char* version();  // the project version, e.g. "0.1.0"
const char* commit();   // the source commit at build time ("<hash>[-dirty]", or "unknown")
}  // namespace liquefy
