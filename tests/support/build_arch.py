"""The names a build of one architecture gives its dispatch: the ISA levels below its best, the CPU
features the bf16 and int8 convolutions need, and the implementations that withholding them
refuses (kernels/include/lasernet/kernels/isa.h and kernels/src/conv_implementation_list.cpp). The scripts take
--arch from CMake (LASERNET_ARCH), since a cross build's tools run under an emulator on a host of
another architecture."""

ARCHES = ("x86_64", "aarch64")

_NAMES = {
    "x86_64": {
        "lower_isas": ("avx2", "scalar"),
        "bf16_feature": "avx512_bf16",
        "int8_feature": "avx512_vnni",
        "bf16_implementation": "brgemm_bf16_6x64_avx512_bf16",
        "int8_implementation": "brgemm_u8s8_6x64_avx512_vnni",
    },
    "aarch64": {
        "lower_isas": ("scalar",),
        "bf16_feature": "bf16",
        "int8_feature": "dotprod",
        "bf16_implementation": "brgemm_bf16_4x24_neon_bf16",
        "int8_implementation": "brgemm_u8s8_4x16_neon_dotprod",
    },
}


def names(arch):
    return _NAMES[arch]


def bf16_refusal(arch):
    n = _NAMES[arch]
    return f"{n['bf16_implementation']} needs {n['bf16_feature']}"


def int8_refusal(arch):
    n = _NAMES[arch]
    return f"{n['int8_implementation']} needs {n['int8_feature']}"
