//! The URScript program that makes a UR arm follow joint targets streamed
//! into RTDE input registers, with a watchdog that stops the arm when the
//! stream stops.

/// Period of the controller loop on a CB3 (125 Hz), seconds.
pub const PERIOD_S: f64 = 0.008;

/// What the follower program needs to know.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FollowerSettings {
    /// First of the six double registers (targets) and the int register (counter).
    pub register_base: usize,
    /// Cycles without a new counter value after which the arm stops.
    pub watchdog_cycles: u32,
    /// Deceleration of the stop, rad/s^2.
    pub stop_deceleration_rad_s2: f64,
    /// servoj look-ahead time, seconds (0.03 to 0.2).
    pub lookahead_s: f64,
    /// servoj gain (100 to 2000).
    pub gain: u32,
}

impl Default for FollowerSettings {
    fn default() -> Self {
        Self {
            register_base: 24,
            watchdog_cycles: 12,
            stop_deceleration_rad_s2: 2.0,
            lookahead_s: 0.1,
            gain: 300,
        }
    }
}

/// The program text, to send on the secondary interface (port 30002).
///
/// Protocol with the client: the client writes the present joint positions
/// and counter 0 before sending the program; the program waits for a
/// positive counter, then each cycle reads the six targets and servoes to
/// them; the client increments the counter with every new target. A counter
/// that does not change for `watchdog_cycles` cycles (a stalled client, a
/// lost connection), or a negative counter (the client's stop), stops the
/// arm with `stopj` and ends the program.
pub fn follower(s: &FollowerSettings) -> String {
    let b = s.register_base;
    let q: Vec<String> = (0..6)
        .map(|k| format!("read_input_float_register({})", b + k))
        .collect();
    format!(
        "def physical_agent_follow():\n\
         \x20 textmsg(\"physical-agent: waiting for targets\")\n\
         \x20 while read_input_integer_register({b}) <= 0:\n\
         \x20   sync()\n\
         \x20 end\n\
         \x20 last = read_input_integer_register({b})\n\
         \x20 stale = 0\n\
         \x20 while True:\n\
         \x20   counter = read_input_integer_register({b})\n\
         \x20   if counter < 0:\n\
         \x20     textmsg(\"physical-agent: stop requested\")\n\
         \x20     break\n\
         \x20   end\n\
         \x20   if counter == last:\n\
         \x20     stale = stale + 1\n\
         \x20   else:\n\
         \x20     stale = 0\n\
         \x20     last = counter\n\
         \x20   end\n\
         \x20   if stale > {watchdog}:\n\
         \x20     textmsg(\"physical-agent: targets stopped arriving\")\n\
         \x20     break\n\
         \x20   end\n\
         \x20   q = [{q}]\n\
         \x20   servoj(q, 0, 0, {period}, {lookahead}, {gain})\n\
         \x20 end\n\
         \x20 stopj({decel})\n\
         end\n",
        watchdog = s.watchdog_cycles,
        q = q.join(", "),
        period = PERIOD_S,
        lookahead = s.lookahead_s,
        gain = s.gain,
        decel = s.stop_deceleration_rad_s2,
    )
}
