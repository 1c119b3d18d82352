// A shared library that is not a liquefy plugin (exports nothing the host looks for).
extern "C" int some_unrelated_function() { return 42; }
