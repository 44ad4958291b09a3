"""The config sections of the robot links (bridges/): the lockstep and watchdog bridge, the
simulated robot, NAOqi and LoLA. The controller's sections are in crawld.config.sections."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from crawld.config.sections import _Section


class BridgeConfig(_Section):
    watchdog_ms: float = Field(100.0, ge=5, le=60000)
    relax_after_s: float = Field(2.0, ge=0, le=600)
    relax_ramp_s: float = Field(1.0, gt=0, le=60)


class SimConfig(_Section):
    physics_hz: float = Field(500.0, ge=100, le=5000)
    control_hz: float = Field(100.0, ge=10, le=1000)
    friction: float = Field(1.0, ge=0, le=10)
    # Bullet's friction is hard Coulomb (a contact sticks until the bound, then slides); MuJoCo's
    # is regularised (a little creep at every force). The same coefficient can suit one and not
    # the other: the 33 kg iCub's pads stick-slip in Bullet at 1.0 (docs/icub.md, "PyBullet").
    bullet_friction: float | None = Field(None, ge=0, le=10, description=(
        "PyBullet only: lateral friction of every link and the plane in place of sim.friction "
        "(Bullet's hard Coulomb friction against MuJoCo's regularised one; MuJoCo ignores it); "
        "None: sim.friction"), json_schema_extra={"unset": "sim.friction"})
    # The iCub's hands stuck and slipped most: with the knees gripping and the hands sliding its
    # pitch cycle has MuJoCo's size and is regular (docs/icub.md, "PyBullet").
    bullet_hand_friction: float | None = Field(None, ge=0, le=10, description=(
        "PyBullet only: lateral friction of the hand-region links (forearm to hand) in place "
        "of sim.bullet_friction; None: sim.bullet_friction"),
        json_schema_extra={"unset": "sim.bullet_friction"})
    kp: float = Field(0.3, gt=0, le=10, description="PyBullet position gain")
    kd: float = Field(1.0, ge=0, le=10, description="PyBullet velocity gain")
    settle_s: float = Field(1.0, ge=0, le=30)
    seed: int = Field(0, ge=0)
    solver_iterations: int = Field(20, ge=1, le=500, description="PyBullet constraint solver")
    contact_stiffness: float = Field(3e4, gt=0, le=1e7, description="N/m, hand/knee pads")
    contact_damping: float = Field(300.0, gt=0, le=1e5, description="N·s/m")
    spawn_jitter: float = Field(0.01, ge=0, le=0.2, description="± rad on spawn joints, by seed")
    # A MEMS gyro's turn-on bias and white noise (docs/gait.md "Heading"): every axis gets the
    # bias, each sample N(0, noise); the gyro reads the mean rate over the control period.
    gyro_bias_dps: float = Field(0.2, ge=-10, le=10, description="gyro bias, °/s, every axis")
    gyro_noise_dps: float = Field(0.05, ge=0, le=10, description="gyro noise, °/s rms per sample")
    # heat and battery (crawld/core/thermal.py; every figure an estimate, docs/reliability.md)
    ambient_c: float = Field(25.0, ge=-20, le=60, description="the room, °C: joints cool to it")
    joint_temp_c: float | list[float] | None = Field(None, description="start temperature, °C: "
                                                     "one value or one per joint (None: ambient)")
    battery_charge: float = Field(1.0, ge=0, le=1, description="start charge, 0..1")
    thermal_r_kw: float = Field(20.0, gt=0, le=100, description="motor to air, K/W")
    thermal_tau_s: float = Field(240.0, gt=0, le=1e5, description="motor heating time constant, s")
    battery_wh: float = Field(48.6, gt=0, le=1000, description="capacity (NAO: 21.6 V × 2.25 Ah)")
    base_load_w: float = Field(15.0, ge=0, le=500, description="CPU and boards, W")
    status_c: list[float] = Field([75.0, 80.0, 90.0], min_length=3, max_length=3,
                                  description="the robot's own status 1, 2, 3 thresholds, °C")

    @field_validator("joint_temp_c")
    @classmethod
    def _temps(cls, v):
        for t in [v] if isinstance(v, (int, float)) else (v or []):
            if not -20 <= t <= 150:
                raise ValueError(f"{t} °C outside -20..150")
        return v

    @field_validator("status_c")
    @classmethod
    def _rising(cls, v):
        if not v[0] < v[1] < v[2]:
            raise ValueError("status thresholds must rise: status 1 < 2 < 3")
        return v


class NaoqiConfig(_Section):
    url: str = Field("tcp://127.0.0.1:9559", pattern=r"^tcps?://[^\s:/]+:\d{1,5}$",
                     description="tcp://HOST:9559, or tcps://HOST:9503 (NAOqi 2.9)")
    backend: Literal["auto", "almotion", "dcm"] = "auto"
    user: str = ""
    password: str = ""
    rate_hz: float = Field(50.0, ge=1, le=200)
    dcm_delay_ms: float = Field(20.0, ge=0, le=1000)
    stiffness_ramp_s: float = Field(1.0, gt=0, le=30, description="stiffness 0 → 1 takes this long")
    manage_autonomous_life: bool = False
    disable_fall_manager: bool = False
    fraction_max_speed: float = Field(0.5, gt=0, le=1,
                                      description="setAngles speed when a command has no limit")
    start_interp_s: float = Field(1.0, gt=0, le=30, description="first motion: measured → command")
    call_timeout_ms: float = Field(500.0, ge=10, le=10000, description="NAOqi call deadline")
    reconnect_min_s: float = Field(0.5, gt=0, le=60, description="first reconnection delay")
    reconnect_max_s: float = Field(5.0, gt=0, le=600, description="delay doubles up to this")


class LolaConfig(_Section):
    """NAO V6 through LoLA (bridges/lola/bridge.py): one MessagePack frame every 12 ms each way."""
    socket: str = Field("/tmp/robocup", min_length=1, description="LoLA's Unix socket")
    stiffness_ramp_s: float = Field(1.0, gt=0, le=30, description="stiffness 0 → 1 takes this long")
    start_interp_s: float = Field(1.0, gt=0, le=30, description="first motion: measured → command")
    frame_timeout_ms: float = Field(100.0, ge=20, le=10000,
                                    description="no frame this long: LoLA lost, reconnect")
    reconnect_min_s: float = Field(0.5, gt=0, le=60, description="first reconnection delay")
    reconnect_max_s: float = Field(5.0, gt=0, le=600, description="delay doubles up to this")
    fsr_contact_kg: float = Field(0.3, ge=0, le=10, description="a foot's FSR sum above this: contact")
