// The XDMF 3 file beside a checkpoint, so that ParaView opens its particles directly
// (docs/checkpoint-format.md, "Viewing a checkpoint").
#pragma once
#include <string>

#include "engine/system.hpp"

namespace qs {

// The XDMF file beside a checkpoint: "dir/name.h5" -> "dir/name.xdmf" (any other
// name gets ".xdmf" appended).
std::string xdmf_path(const std::string& h5_path);

// Writes xdmf_path(h5_path) atomically, describing the particles of sys as the datasets
// of the checkpoint h5_path (which must hold sys).
void write_xdmf(const System& sys, const std::string& h5_path);

}  // namespace qs
