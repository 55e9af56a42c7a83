// SPDX-License-Identifier: MIT
// Exit status 0 when the processor running the build has FMA (see CMakeLists.txt).
int main() {
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
  return __builtin_cpu_supports("fma") ? 0 : 1;
#else
  return 1;
#endif
}
