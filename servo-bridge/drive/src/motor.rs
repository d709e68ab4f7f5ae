//! The servo's drive as the physics sees it and the bridge inverts it: a DC motor behind a
//! gearbox, reduced to the output shaft,
//!
//! `tau = tau_stall (u V / V_nominal - omega / omega_no_load)`, `u = PWM / 1023` in -1..=1,
//!
//! (PROTOCOL.md: an approximation to calibrate against a real servo). The duty chops the supply
//! `V`, so the drive's voltage is `u V`; the back-EMF does not depend on it. `tau_stall` and
//! `omega_no_load` are given at `V_nominal` (7.4 V for the DRS-0101): a full 8.4 V pack gives 13 %
//! more torque at the same duty, which [`Motor::duty_for`] takes out when told the supply. With
//! the windings shorted (brake, `u = 0`) the back-EMF term alone acts: `tau = -(tau_stall /
//! omega_no_load) omega`.

use tellegen_herkulex::units::MAX_PWM;

/// DC motor + gearbox at the output shaft.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motor {
    /// Output torque at full duty and zero speed [N m].
    pub stall_torque: f64,
    /// Output speed at full duty and zero torque [rad/s].
    pub no_load_speed: f64,
    /// The supply the two are given at \[V\].
    pub nominal_voltage: f64,
}

impl Motor {
    /// The DRS-0101 at 7.4 V: 12 kgf cm (1.18 N m) stall, 0.166 s / 60 deg (6.31 rad/s) no load
    /// (PROTOCOL.md; the stall figure is the commonly quoted one, not verified against the manual
    /// or a servo: `tellegen servos identify` measures a set's drives, `[bridge.motor]`).
    pub const DRS_0101: Motor = Motor {
        stall_torque: 1.18,
        no_load_speed: std::f64::consts::FRAC_PI_3 / 0.166,
        nominal_voltage: 7.4,
    };

    /// Output torque at duty `u` (-1..=1) and output speed `omega` at the nominal supply [N m].
    pub fn torque(&self, u: f64, omega: f64) -> f64 {
        self.torque_at(u, omega, self.nominal_voltage)
    }

    /// Output torque at duty `u` and output speed `omega` with the drive supplied at `volts`
    /// [N m].
    pub fn torque_at(&self, u: f64, omega: f64, volts: f64) -> f64 {
        self.stall_torque * (u * volts / self.nominal_voltage - omega / self.no_load_speed)
    }

    /// Output torque with the windings shorted (brake) [N m].
    pub fn brake_torque(&self, omega: f64) -> f64 {
        self.torque(0.0, omega)
    }

    /// The output torques the drive can give at `omega` with its duty within `-max_duty..=
    /// max_duty` (0..=1): the torque-speed line at both ends [N m].
    pub fn torque_range(&self, omega: f64, max_duty: f64) -> (f64, f64) {
        (self.torque(-max_duty, omega), self.torque(max_duty, omega))
    }

    /// The duty that yields `tau` at `omega` with the drive supplied at `volts`, saturated to
    /// -1..=1.
    pub fn duty_for(&self, tau: f64, omega: f64, volts: f64) -> f64 {
        ((tau / self.stall_torque + omega / self.no_load_speed) * self.nominal_voltage / volts)
            .clamp(-1.0, 1.0)
    }

    /// The PWM value that yields `tau` at `omega` supplied at `volts`, saturated to `max_pwm`
    /// (<= 1023).
    pub fn pwm_for(&self, tau: f64, omega: f64, max_pwm: u16, volts: f64) -> i16 {
        let m = f64::from(max_pwm.min(MAX_PWM));
        (self.duty_for(tau, omega, volts) * f64::from(MAX_PWM))
            .round()
            .clamp(-m, m) as i16
    }
}

/// How joint `i` of the model is driven: which servo, in which sense, from which zero, through
/// which extra gear (a set file's `[[bridge.servo]]` table, `tellegen_servo_bridge::ServoTable`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointServo {
    /// Servo id on the bus (0..=253).
    pub id: u8,
    /// +1 or -1: the servo's positive sense along the joint's.
    pub direction: f64,
    /// Calibrated position at joint coordinate 0 \[counts\].
    pub zero_counts: f64,
    /// Servo revolutions per joint revolution (1 = the servo horn is the joint).
    pub gear: f64,
}

impl JointServo {
    /// Servo `id` driving the joint directly, 0 at the centre position.
    pub fn direct(id: u8) -> JointServo {
        JointServo {
            id,
            direction: 1.0,
            zero_counts: f64::from(tellegen_herkulex::units::CENTRE_COUNTS),
            gear: 1.0,
        }
    }

    /// What is wrong with this mapping, if anything: `(key, message)`.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if self.id > tellegen_herkulex::packet::MAX_ID {
            return Err(("id", format!("{} is not a servo id 0..=253", self.id)));
        }
        if self.direction != 1.0 && self.direction != -1.0 {
            return Err(("direction", format!("{} is not 1 or -1", self.direction)));
        }
        let max = f64::from(tellegen_herkulex::units::MAX_COUNTS);
        if !(self.zero_counts.is_finite() && (0.0..=max).contains(&self.zero_counts)) {
            return Err((
                "zero_counts",
                format!("{} is out of range 0..={max}", self.zero_counts),
            ));
        }
        if !(self.gear.is_finite() && self.gear.abs() >= 1e-3) {
            return Err(("gear", format!("{} is not a gear ratio", self.gear)));
        }
        Ok(())
    }

    /// Servo shaft angle from the centre \[rad\] of joint coordinate `q`.
    pub fn servo_angle(&self, q: f64) -> f64 {
        self.direction * self.gear * q + self.zero_offset_rad()
    }

    /// Joint coordinate of servo shaft angle `theta` (from the centre) \[rad\].
    pub fn joint_angle(&self, theta: f64) -> f64 {
        (theta - self.zero_offset_rad()) / (self.direction * self.gear)
    }

    /// Servo shaft speed of joint speed `qd`.
    pub fn servo_speed(&self, qd: f64) -> f64 {
        self.direction * self.gear * qd
    }

    /// Joint speed of servo shaft speed `omega` (the inverse of [`JointServo::servo_speed`]).
    pub fn joint_speed(&self, omega: f64) -> f64 {
        omega / (self.direction * self.gear)
    }

    /// Joint torque of servo output torque `tau` (power is conserved through the gear).
    pub fn joint_torque(&self, tau: f64) -> f64 {
        self.direction * self.gear * tau
    }

    /// Servo output torque that yields joint torque `tau`.
    pub fn servo_torque(&self, tau: f64) -> f64 {
        tau / (self.direction * self.gear)
    }

    fn zero_offset_rad(&self) -> f64 {
        (self.zero_counts - f64::from(tellegen_herkulex::units::CENTRE_COUNTS))
            * tellegen_herkulex::units::RAD_PER_COUNT
    }
}
