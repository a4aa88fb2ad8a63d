from ._fovservo import (
    Scenario as Scenario,
    Servo as Servo,
    __version__ as __version__,
    compare as compare,
    preset_description as preset_description,
    preset_toml as preset_toml,
    simulate as simulate,
    sweep as sweep,
)

def presets() -> list[str]: ...
