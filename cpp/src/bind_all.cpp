// SPDX-License-Identifier: MIT
#include "bindings.hpp"

namespace nidmpc::python {

void bind_all(pybind11::module_& /*m*/) {}

}  // namespace nidmpc::python
