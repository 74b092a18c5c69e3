//! The state the G1 publishes on `rt/lowstate` (IDL module `unitree_hg`,
//! `LowState_`): every motor's position, the IMU, the machine mode the
//! commands must echo, and a CRC over the message laid out as C structs.

use serde::{Deserialize, Serialize};

use super::command::{crc_of_c_layout, MOTORS};

/// `IMUState_`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ImuState {
    /// Orientation quaternion (w, x, y, z).
    pub quaternion: [f32; 4],
    /// Angular rate, rad/s.
    pub gyroscope: [f32; 3],
    /// Linear acceleration, m/s^2.
    pub accelerometer: [f32; 3],
    /// Roll, pitch, yaw, radians.
    pub rpy: [f32; 3],
    /// Degrees Celsius.
    pub temperature: i16,
}

/// `MotorState_`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MotorState {
    /// Motor mode.
    pub mode: u8,
    /// Position, radians.
    pub q: f32,
    /// Velocity, rad/s.
    pub dq: f32,
    /// Acceleration, rad/s^2.
    pub ddq: f32,
    /// Estimated torque, N m.
    pub tau_est: f32,
    /// Winding and case temperatures, degrees Celsius.
    pub temperature: [i16; 2],
    /// Supply voltage, volts.
    pub vol: f32,
    /// Sensor words.
    pub sensor: [u32; 2],
    /// Fault flags.
    pub motorstate: u32,
    /// Reserved.
    pub reserve: [u32; 4],
}

/// `LowState_`; arrays longer than 32 are split for serde (CDR lays a pair
/// of arrays out as one).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LowState {
    /// Firmware version words.
    pub version: [u32; 2],
    /// Ankle mode (parallel 0, series 1).
    pub mode_pr: u8,
    /// The robot type's machine mode, echoed by every command.
    pub mode_machine: u8,
    /// Milliseconds since start.
    pub tick: u32,
    /// The IMU.
    pub imu_state: ImuState,
    /// Motors 0-31 and 32-34, by vendor index.
    pub motor_state: ([MotorState; 32], [MotorState; MOTORS - 32]),
    /// The wireless remote's bytes.
    pub wireless_remote: ([u8; 32], [u8; 8]),
    /// Reserved.
    pub reserve: [u32; 4],
    /// CRC of everything before it, laid out as C structs.
    pub crc: u32,
}

/// Size of `LowState_` laid out as C structs, bytes.
pub const C_SIZE: usize = 2092;

impl LowState {
    /// Motor `k` by vendor index.
    pub fn motor(&self, k: usize) -> &MotorState {
        if k < 32 {
            &self.motor_state.0[k]
        } else {
            &self.motor_state.1[k - 32]
        }
    }

    /// Motor `k`, to change (fakes and tests).
    pub fn motor_mut(&mut self, k: usize) -> &mut MotorState {
        if k < 32 {
            &mut self.motor_state.0[k]
        } else {
            &mut self.motor_state.1[k - 32]
        }
    }

    /// The message laid out as the C structs are, little-endian (the IMU
    /// padded to 56 bytes, each motor 56 bytes), the CRC's input.
    pub fn c_layout(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(C_SIZE);
        let put = |out: &mut Vec<u8>, b: &[u8]| out.extend_from_slice(b);
        let pad4 = |out: &mut Vec<u8>| {
            while !out.len().is_multiple_of(4) {
                out.push(0);
            }
        };
        for v in self.version {
            put(&mut out, &v.to_le_bytes());
        }
        put(&mut out, &[self.mode_pr, self.mode_machine]);
        pad4(&mut out);
        put(&mut out, &self.tick.to_le_bytes());
        let imu = &self.imu_state;
        for v in imu
            .quaternion
            .iter()
            .chain(&imu.gyroscope)
            .chain(&imu.accelerometer)
            .chain(&imu.rpy)
        {
            put(&mut out, &v.to_le_bytes());
        }
        put(&mut out, &imu.temperature.to_le_bytes());
        pad4(&mut out);
        for k in 0..MOTORS {
            let m = self.motor(k);
            out.push(m.mode);
            pad4(&mut out);
            for v in [m.q, m.dq, m.ddq, m.tau_est] {
                put(&mut out, &v.to_le_bytes());
            }
            for t in m.temperature {
                put(&mut out, &t.to_le_bytes());
            }
            put(&mut out, &m.vol.to_le_bytes());
            for w in m
                .sensor
                .iter()
                .chain(std::iter::once(&m.motorstate))
                .chain(&m.reserve)
            {
                put(&mut out, &w.to_le_bytes());
            }
        }
        put(&mut out, &self.wireless_remote.0);
        put(&mut out, &self.wireless_remote.1);
        for w in self.reserve.iter().chain(std::iter::once(&self.crc)) {
            put(&mut out, &w.to_le_bytes());
        }
        debug_assert_eq!(out.len(), C_SIZE);
        out
    }

    /// The CRC the message should carry.
    pub fn checksum(&self) -> u32 {
        crc_of_c_layout(&self.c_layout())
    }

    /// Sets the CRC (fakes and tests).
    pub fn seal(&mut self) {
        self.crc = self.checksum();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_state_is_laid_out_as_the_c_structs() {
        let mut s = LowState {
            version: [1, 2],
            mode_pr: 1,
            mode_machine: 4,
            tick: 99,
            ..Default::default()
        };
        s.imu_state.temperature = -3;
        s.motor_mut(0).mode = 1;
        s.motor_mut(0).q = 0.5;
        s.motor_mut(34).reserve[3] = 6;
        s.wireless_remote.1[7] = 0xAB;
        let b = s.c_layout();
        assert_eq!(b.len(), 2092);
        assert_eq!(&b[8..12], &[1, 4, 0, 0]);
        assert_eq!(&b[12..16], &99u32.to_le_bytes());
        // IMU at 16: 13 floats, the temperature, two bytes of padding.
        assert_eq!(&b[68..70], &(-3i16).to_le_bytes());
        // Motor 0 at 72, 56 bytes each.
        assert_eq!(&b[72..76], &[1, 0, 0, 0]);
        assert_eq!(&b[76..80], &0.5f32.to_le_bytes());
        assert_eq!(&b[72 + 35 * 56 - 4..72 + 35 * 56], &6u32.to_le_bytes());
        assert_eq!(b[2032 + 39], 0xAB);
        s.seal();
        let mut t = s.clone();
        t.motor_mut(20).q = 0.25;
        assert_ne!(t.checksum(), s.crc);
        assert_eq!(s.checksum(), s.crc);
    }
}
