#pragma once

#include <string>
#include <vector>

namespace lasernet::kernels {

// Instruction sets the kernels are compiled for, ordered from least to most capable.
enum class Isa { kScalar = 0, kAvx2 = 1, kAvx512 = 2 };

const char* isa_name(Isa isa);

// Parses "scalar", "avx2" or "avx512"; throws std::invalid_argument naming the text otherwise.
Isa parse_isa(const std::string& text);

// What this CPU can run, from CPUID (AVX2 also requires FMA; AVX-512 requires F, DQ, BW and VL).
Isa detected_isa();

// Every ISA the CPU can run, least capable first; tests loop over these.
std::vector<Isa> supported_isas();

// The ISA the kernels use: the detected one, lowered by the LASERNET_ISA environment variable
// (read once) and by set_isa_limit(). Never higher than what the CPU supports.
Isa active_isa();

// Caps the kernels at `limit` (or lower, if the CPU lacks it). Not thread-safe against running
// kernels: call it before inference starts.
void set_isa_limit(Isa limit);

}  // namespace lasernet::kernels
