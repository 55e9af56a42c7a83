// SPDX-License-Identifier: MIT
#include <pybind11/pybind11.h>

#include "bindings.hpp"

PYBIND11_MODULE(_core, m) {
  m.doc() = "nidmpc._core: compiled core of nidmpc (PMPC for the near-identity diffeomorphism)";
  m.attr("__version__") = NIDMPC_VERSION_INFO;
  nidmpc::python::bind_all(m);
}
