"""ModelConfig: every size of the FUSER network, stored as JSON in the weights file
(docs/MODEL_SPEC.md, "Config"). Field order and names are those of the spec."""
import dataclasses
import json
from dataclasses import dataclass, field
from typing import List


@dataclass
class ModelConfig:
    name: str = "tiny"
    voxel: float = 0.05
    in_channels: int = 4
    enc_channels: List[int] = field(default_factory=lambda: [8, 16, 32, 32])
    dim: int = 32
    heads: int = 2
    blocks: int = 2
    registers: int = 5
    mlp_ratio: int = 4
    pe_min_wavelength: float = 0.5
    pe_max_wavelength: float = 50.0
    head_blocks: int = 2
    head_res_blocks: int = 2
    world_head: bool = True
    bn_eps: float = 1e-5
    ln_eps: float = 1e-6
    qk_ln_eps: float = 1e-5

    # Derived sizes (not serialised).
    @property
    def levels(self) -> int:
        return len(self.enc_channels) - 1

    @property
    def final_stride(self) -> int:
        return 1 << self.levels

    @property
    def head_dim(self) -> int:
        return self.dim // self.heads

    @property
    def pe_frequencies(self) -> int:
        return self.dim // 6

    @staticmethod
    def tiny() -> "ModelConfig":
        return ModelConfig()

    @staticmethod
    def small() -> "ModelConfig":
        return ModelConfig(name="small", enc_channels=[32, 64, 128, 256], dim=256, heads=8, blocks=8)

    @staticmethod
    def large() -> "ModelConfig":
        return ModelConfig(name="large", voxel=0.025, enc_channels=[64, 128, 256, 512, 1024],
                           dim=1024, heads=16, blocks=32)

    @staticmethod
    def preset(name: str) -> "ModelConfig":
        presets = {"tiny": ModelConfig.tiny, "small": ModelConfig.small, "large": ModelConfig.large}
        if name not in presets:
            raise ValueError(f"unknown config preset '{name}' (expected tiny, small or large)")
        return presets[name]()

    def validate(self) -> "ModelConfig":
        def need(ok, what):
            if not ok:
                raise ValueError(f"invalid model config: {what}")
        need(isinstance(self.name, str) and self.name, "name must be a non-empty string")
        need(self.voxel > 0, f"voxel must be > 0, got {self.voxel}")
        need(self.in_channels == 4, f"in_channels must be 4 ([1,x,y,z]), got {self.in_channels}")
        need(len(self.enc_channels) >= 2, "enc_channels needs the stem width and at least one level")
        need(all(int(c) > 0 for c in self.enc_channels), "enc_channels must be positive")
        need(self.dim > 0 and self.heads > 0, "dim and heads must be positive")
        need(self.dim % self.heads == 0, f"dim {self.dim} is not divisible by heads {self.heads}")
        need(self.dim >= 6, f"dim must be >= 6 for the positional encoding, got {self.dim}")
        need(self.blocks >= 2, f"blocks must be >= 2 (the heads read the last two), got {self.blocks}")
        need(self.registers >= 0, "registers must be >= 0")
        need(self.mlp_ratio > 0, "mlp_ratio must be > 0")
        need(0 < self.pe_min_wavelength <= self.pe_max_wavelength, "need 0 < pe_min_wavelength <= pe_max_wavelength")
        need(self.head_blocks >= 0 and self.head_res_blocks >= 0, "head block counts must be >= 0")
        need(self.bn_eps > 0 and self.ln_eps > 0 and self.qk_ln_eps > 0, "eps values must be > 0")
        return self

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    @staticmethod
    def from_dict(d: dict) -> "ModelConfig":
        names = [f.name for f in dataclasses.fields(ModelConfig)]
        unknown = [k for k in d if k not in names]
        if unknown:
            raise ValueError(f"unknown model config field(s): {unknown}")
        missing = [k for k in names if k not in d]
        if missing:
            raise ValueError(f"model config is missing field(s): {missing}")
        kw = dict(d)
        for k in ("in_channels", "dim", "heads", "blocks", "registers", "mlp_ratio", "head_blocks", "head_res_blocks"):
            if isinstance(kw[k], bool) or not isinstance(kw[k], int):
                raise ValueError(f"model config field '{k}' must be an integer, got {kw[k]!r}")
        if not isinstance(kw["world_head"], bool):
            raise ValueError(f"model config field 'world_head' must be a boolean, got {kw['world_head']!r}")
        kw["enc_channels"] = [int(c) for c in kw["enc_channels"]]
        for k in ("voxel", "pe_min_wavelength", "pe_max_wavelength", "bn_eps", "ln_eps", "qk_ln_eps"):
            kw[k] = float(kw[k])
        return ModelConfig(**kw).validate()

    @staticmethod
    def from_json(text: str) -> "ModelConfig":
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"model config is not valid JSON: {e}") from None
        if not isinstance(d, dict):
            raise ValueError("model config JSON must be an object")
        return ModelConfig.from_dict(d)
