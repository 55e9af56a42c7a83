// SPDX-License-Identifier: MIT
#pragma once

#include <pybind11/pybind11.h>

namespace nidmpc::python {

void bind_all(pybind11::module_& m);

}  // namespace nidmpc::python
