//! The command the G1's arm interface takes (IDL module `unitree_hg`): the
//! `LowCmd_` published on `rt/arm_sdk` to take over the arms while the
//! locomotion controller keeps balance, its CRC, and the blend-weight ramps
//! before and after a motion.

use serde::{Deserialize, Serialize};

/// Motors in a `LowCmd_` (29 joints and spares).
pub const MOTORS: usize = 35;

/// Vendor index of the first joint the arm SDK drives (waist yaw); the arm
/// SDK covers waist 12-14, left arm 15-21, right arm 22-28.
pub const FIRST_ARM_SDK_JOINT: usize = 12;

/// Joints the arm SDK drives.
pub const ARM_SDK_JOINTS: usize = 17;

/// The motor slot whose `q` is the arm SDK's blend weight (1 takes the arms
/// over, 0 hands them back).
pub const WEIGHT_SLOT: usize = 29;

/// Size of the message laid out as C structs, the CRC's input, bytes.
pub const C_SIZE: usize = 1004;

/// The vendor examples' command period, seconds.
pub const PERIOD_S: f64 = 0.02;

/// One motor's command.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MotorCmd {
    /// Motor mode (1 enable).
    pub mode: u8,
    /// Target position, radians.
    pub q: f32,
    /// Target velocity, rad/s.
    pub dq: f32,
    /// Feed-forward torque, N m.
    pub tau: f32,
    /// Position gain.
    pub kp: f32,
    /// Velocity gain.
    pub kd: f32,
    /// Reserved.
    pub reserve: u32,
}

/// The `LowCmd_` message.
#[derive(Clone, Debug, PartialEq)]
pub struct LowCmd {
    /// Parallel (0) or series (1) ankle mode.
    pub mode_pr: u8,
    /// The robot type's machine mode, echoed from `LowState_`.
    pub mode_machine: u8,
    /// Per motor, by vendor index.
    pub motor_cmd: [MotorCmd; MOTORS],
    /// Reserved.
    pub reserve: [u32; 4],
    /// CRC of everything before it (see [`LowCmd::seal`]).
    pub crc: u32,
}

impl Default for LowCmd {
    fn default() -> Self {
        Self {
            mode_pr: 0,
            mode_machine: 0,
            motor_cmd: [MotorCmd::default(); MOTORS],
            reserve: [0; 4],
            crc: 0,
        }
    }
}

impl LowCmd {
    /// The message laid out as the C structs are, little-endian: `u8 u8`,
    /// two bytes of padding, per motor `u8`, three bytes of padding, five
    /// `f32` and a `u32`, then four reserved `u32` and the CRC.
    pub fn c_layout(&self) -> [u8; C_SIZE] {
        let mut out = [0u8; C_SIZE];
        out[0] = self.mode_pr;
        out[1] = self.mode_machine;
        let mut at = 4;
        for m in &self.motor_cmd {
            out[at] = m.mode;
            at += 4;
            for v in [m.q, m.dq, m.tau, m.kp, m.kd] {
                out[at..at + 4].copy_from_slice(&v.to_le_bytes());
                at += 4;
            }
            out[at..at + 4].copy_from_slice(&m.reserve.to_le_bytes());
            at += 4;
        }
        for r in self.reserve.iter().chain(std::iter::once(&self.crc)) {
            out[at..at + 4].copy_from_slice(&r.to_le_bytes());
            at += 4;
        }
        debug_assert_eq!(at, C_SIZE);
        out
    }

    /// The CRC the robot expects: CRC-32/MPEG-2 run over the little-endian
    /// 32-bit words before the CRC word, each word most significant bit first.
    pub fn checksum(&self) -> u32 {
        crc_of_c_layout(&self.c_layout())
    }

    /// Sets the CRC; the robot drops a message whose CRC is wrong.
    pub fn seal(&mut self) {
        self.crc = self.checksum();
    }
}

/// `LowCmd_` as serde sees it, for the DDS writer: the motors split 32 + 3
/// (serde's arrays stop at 32; CDR lays a pair of arrays out as one).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LowCmdWire {
    mode_pr: u8,
    mode_machine: u8,
    motor_cmd: ([MotorCmd; 32], [MotorCmd; MOTORS - 32]),
    reserve: [u32; 4],
    crc: u32,
}

impl From<&LowCmd> for LowCmdWire {
    fn from(c: &LowCmd) -> Self {
        Self {
            mode_pr: c.mode_pr,
            mode_machine: c.mode_machine,
            motor_cmd: (
                std::array::from_fn(|k| c.motor_cmd[k]),
                std::array::from_fn(|k| c.motor_cmd[32 + k]),
            ),
            reserve: c.reserve,
            crc: c.crc,
        }
    }
}

impl From<&LowCmdWire> for LowCmd {
    fn from(w: &LowCmdWire) -> Self {
        Self {
            mode_pr: w.mode_pr,
            mode_machine: w.mode_machine,
            motor_cmd: std::array::from_fn(|k| {
                if k < 32 {
                    w.motor_cmd.0[k]
                } else {
                    w.motor_cmd.1[k - 32]
                }
            }),
            reserve: w.reserve,
            crc: w.crc,
        }
    }
}

/// The CRC of a message laid out as C structs: over its little-endian
/// 32-bit words, the last (the CRC itself) left out.
pub fn crc_of_c_layout(bytes: &[u8]) -> u32 {
    let words: Vec<u32> = bytes[..bytes.len() - 4]
        .chunks_exact(4)
        .map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
        .collect();
    crc32_words(&words)
}

/// CRC-32/MPEG-2 (polynomial 0x04C11DB7, initial value 0xFFFFFFFF, no
/// reflection, no final xor) over 32-bit words, each most significant bit
/// first, as the vendor's `crc32_core` computes it.
pub fn crc32_words(words: &[u32]) -> u32 {
    const POLYNOMIAL: u32 = 0x04C1_1DB7;
    let mut crc = 0xFFFF_FFFFu32;
    for &word in words {
        for bit in (0..32).rev() {
            let carry = crc & 0x8000_0000 != 0;
            crc <<= 1;
            if carry {
                crc ^= POLYNOMIAL;
            }
            if word >> bit & 1 == 1 {
                crc ^= POLYNOMIAL;
            }
        }
    }
    crc
}

/// Gains of the arm SDK's joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// Position gain (the vendor examples use 60).
    pub kp: f32,
    /// Velocity gain (the vendor examples use 1.5).
    pub kd: f32,
}

impl Default for Gains {
    fn default() -> Self {
        Self { kp: 60.0, kd: 1.5 }
    }
}

/// An `rt/arm_sdk` command: `targets_rad` for vendor joints 12-28 in order,
/// blend `weight` in 0..1, sealed with its CRC.
pub fn arm_sdk_command(
    targets_rad: &[f64; ARM_SDK_JOINTS],
    weight: f64,
    gains: Gains,
    mode_machine: u8,
) -> LowCmd {
    let mut cmd = LowCmd {
        mode_machine,
        ..Default::default()
    };
    for (k, q) in targets_rad.iter().enumerate() {
        cmd.motor_cmd[FIRST_ARM_SDK_JOINT + k] = MotorCmd {
            mode: 1,
            q: *q as f32,
            kp: gains.kp,
            kd: gains.kd,
            ..Default::default()
        };
    }
    cmd.motor_cmd[WEIGHT_SLOT].q = weight.clamp(0.0, 1.0) as f32;
    cmd.seal();
    cmd
}

/// Blend weights, one per command period, going from `from` to `to` in
/// `duration_s` (both ends included): the ramp up before a motion (0 to 1)
/// and down after it (1 to 0), so the arms are never taken over or handed
/// back with a jump.
pub fn weight_ramp(from: f64, to: f64, duration_s: f64) -> Vec<f64> {
    let steps = (duration_s / PERIOD_S).ceil().max(1.0) as usize;
    (0..=steps)
        .map(|k| from + (to - from) * k as f64 / steps as f64)
        .collect()
}

/// The arm SDK's 17 targets taken from an embodiment's joint vector by
/// joint name, for the vendor's names in vendor order.
pub fn vendor_order(
    names: &[String],
    q: &[f64],
    vendor_names: &[&str; ARM_SDK_JOINTS],
) -> Result<[f64; ARM_SDK_JOINTS], String> {
    let mut out = [0.0; ARM_SDK_JOINTS];
    for (slot, vendor) in out.iter_mut().zip(vendor_names) {
        let k = names
            .iter()
            .position(|n| n == vendor)
            .ok_or_else(|| format!("the joint vector has no \"{vendor}\""))?;
        *slot = q[k];
    }
    Ok(out)
}

/// The G1's vendor joint names for indices 12-28.
pub const VENDOR_ARM_SDK_NAMES: [&str; ARM_SDK_JOINTS] = [
    "waist_yaw_joint",
    "waist_roll_joint",
    "waist_pitch_joint",
    "left_shoulder_pitch_joint",
    "left_shoulder_roll_joint",
    "left_shoulder_yaw_joint",
    "left_elbow_joint",
    "left_wrist_roll_joint",
    "left_wrist_pitch_joint",
    "left_wrist_yaw_joint",
    "right_shoulder_pitch_joint",
    "right_shoulder_roll_joint",
    "right_shoulder_yaw_joint",
    "right_elbow_joint",
    "right_wrist_roll_joint",
    "right_wrist_pitch_joint",
    "right_wrist_yaw_joint",
];

#[cfg(test)]
mod tests {
    use super::*;

    /// CRC-32/MPEG-2 over bytes, written the textbook way, as the reference.
    fn crc32_mpeg2_bytes(bytes: &[u8]) -> u32 {
        let mut crc = 0xFFFF_FFFFu32;
        for &b in bytes {
            crc ^= (b as u32) << 24;
            for _ in 0..8 {
                crc = if crc & 0x8000_0000 != 0 {
                    (crc << 1) ^ 0x04C1_1DB7
                } else {
                    crc << 1
                };
            }
        }
        crc
    }

    #[test]
    fn the_crc_is_crc32_mpeg2_over_the_words_most_significant_byte_first() {
        // The catalogue's check value of CRC-32/MPEG-2.
        assert_eq!(crc32_mpeg2_bytes(b"123456789"), 0x0376_E6E7);
        let words = [0x3132_3334u32, 0x3536_3738, 0xDEAD_BEEF];
        let be: Vec<u8> = words.iter().flat_map(|w| w.to_be_bytes()).collect();
        assert_eq!(crc32_words(&words), crc32_mpeg2_bytes(&be));
    }

    #[test]
    fn the_message_is_laid_out_as_the_c_structs() {
        let mut cmd = LowCmd {
            mode_pr: 1,
            mode_machine: 5,
            ..Default::default()
        };
        cmd.motor_cmd[0] = MotorCmd {
            mode: 1,
            q: 0.5,
            dq: -1.0,
            tau: 2.0,
            kp: 60.0,
            kd: 1.5,
            reserve: 7,
        };
        cmd.reserve[3] = 9;
        let b = cmd.c_layout();
        assert_eq!(b.len(), 1004);
        assert_eq!(&b[..4], &[1, 5, 0, 0]);
        // Motor 0 at byte 4: mode, 3 bytes padding, then the floats.
        assert_eq!(&b[4..8], &[1, 0, 0, 0]);
        assert_eq!(&b[8..12], &0.5f32.to_le_bytes());
        assert_eq!(&b[12..16], &(-1.0f32).to_le_bytes());
        assert_eq!(&b[24..28], &1.5f32.to_le_bytes());
        assert_eq!(&b[28..32], &7u32.to_le_bytes());
        // Each motor is 28 bytes; the reserved words and the CRC close it.
        assert_eq!(4 + 35 * 28 + 5 * 4, 1004);
        assert_eq!(&b[996..1000], &9u32.to_le_bytes());
        cmd.seal();
        let b = cmd.c_layout();
        assert_eq!(
            u32::from_le_bytes(b[1000..1004].try_into().unwrap()),
            cmd.crc
        );
        // The CRC covers the 250 words before it, and every field changes it.
        let mut other = cmd.clone();
        other.motor_cmd[20].kd = 1.6;
        assert_ne!(other.checksum(), cmd.crc);
        // On the wire CDR aligns each field by its own size, not by its
        // struct's: motor 0's mode follows the two mode bytes directly, so
        // the payload is 1,000 bytes, not the C layout's 1,004, and the
        // CRC is computed over a layout that never travels.
        let wire = ros2_client::dds::rustdds::cdr_encoding::to_vec::<_, byteorder::LittleEndian>(
            &LowCmdWire::from(&cmd),
        )
        .unwrap();
        assert_eq!(wire.len(), 1000);
        assert_eq!(&wire[..4], &[1, 5, 1, 0]);
        assert_eq!(&wire[4..8], &0.5f32.to_le_bytes());
        assert_eq!(&wire[24..28], &7u32.to_le_bytes());
        assert_eq!(&wire[996..1000], &cmd.crc.to_le_bytes());
        assert_eq!(LowCmd::from(&LowCmdWire::from(&cmd)), cmd);
    }

    #[test]
    fn arm_sdk_commands_carry_the_targets_by_vendor_index_and_the_weight_in_slot_29() {
        let targets: [f64; ARM_SDK_JOINTS] = std::array::from_fn(|k| k as f64 * 0.1);
        let cmd = arm_sdk_command(&targets, 0.25, Gains::default(), 3);
        for k in 0..ARM_SDK_JOINTS {
            let m = cmd.motor_cmd[12 + k];
            assert_eq!(
                (m.mode, m.q, m.kp, m.kd),
                (1, (k as f64 * 0.1) as f32, 60.0, 1.5)
            );
        }
        assert_eq!(cmd.motor_cmd[29].q, 0.25);
        assert_eq!(
            cmd.motor_cmd[0],
            MotorCmd::default(),
            "the legs are left alone"
        );
        assert_eq!(cmd.crc, cmd.checksum());
        assert_eq!(
            arm_sdk_command(&targets, 3.0, Gains::default(), 3).motor_cmd[29].q,
            1.0
        );
    }

    #[test]
    fn the_weight_ramps_up_and_down_without_a_jump() {
        let up = weight_ramp(0.0, 1.0, 1.0);
        assert_eq!((up[0], *up.last().unwrap()), (0.0, 1.0));
        assert_eq!(up.len(), 51);
        assert!(up
            .windows(2)
            .all(|w| w[1] > w[0] && w[1] - w[0] <= 0.02 + 1e-12));
        let down = weight_ramp(1.0, 0.0, 0.5);
        assert!(down.windows(2).all(|w| w[1] < w[0]));
        assert_eq!(*down.last().unwrap(), 0.0);
    }

    #[test]
    fn the_shipped_g1_embodiment_maps_onto_the_vendor_order() {
        let e = pa_embodiment::shipped("g1").unwrap();
        let names = e.joint_names();
        // Distinct values, so a wrong mapping shows.
        let q: Vec<f64> = (0..names.len()).map(|k| k as f64 * 0.01).collect();
        let ordered = vendor_order(&names, &q, &VENDOR_ARM_SDK_NAMES).unwrap();
        // Waist first, then the left arm; the hand "joint" is skipped.
        assert_eq!(ordered[..3], [0.0, 0.01, 0.02]);
        assert_eq!(ordered[3], 0.03);
        let right_pitch = names
            .iter()
            .position(|n| n == "right_shoulder_pitch_joint")
            .unwrap();
        assert_eq!(ordered[10], q[right_pitch]);
        assert!(vendor_order(&names[1..], &q[1..], &VENDOR_ARM_SDK_NAMES).is_err());
    }
}
