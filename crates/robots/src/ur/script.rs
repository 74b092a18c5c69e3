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
    /// Cycles without a new counter value after which the arm stops
    /// (12 at 125 Hz: 96 ms).
    pub watchdog_cycles: u32,
    /// Cycles the program waits for its first target before it ends.
    pub start_wait_cycles: u32,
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
            start_wait_cycles: 250,
            stop_deceleration_rad_s2: 2.0,
            lookahead_s: 0.1,
            gain: 300,
        }
    }
}

/// The program text, to send on the secondary interface (port 30002).
///
/// Protocol with the client: before sending the program the client writes
/// the present joint positions and a session counter N larger than any
/// counter the controller has echoed. The program echoes the counter it
/// reads into the output int register of the same number every cycle, so
/// the client sees N come back once the program runs; it waits (at most
/// `start_wait_cycles`) for a counter above N (or the client's stop), then each cycle reads the six
/// targets and servoes to them, and the client increments the counter with
/// every new target. A counter that does not change for `watchdog_cycles`
/// cycles (a stalled client, a lost connection), or a negative counter (the
/// client's stop), stops the arm with `stopj` and ends the program.
pub fn follower(s: &FollowerSettings) -> String {
    let b = s.register_base;
    let q: Vec<String> = (0..6)
        .map(|k| format!("read_input_float_register({})", b + k))
        .collect();
    format!(
        "def physical_agent_follow():\n\
         \x20 session = read_input_integer_register({b})\n\
         \x20 write_output_integer_register({b}, session)\n\
         \x20 textmsg(\"physical-agent: waiting for targets\")\n\
         \x20 waited = 0\n\
         \x20 counter = read_input_integer_register({b})\n\
         \x20 while counter >= 0 and counter <= session:\n\
         \x20   waited = waited + 1\n\
         \x20   if waited > {start_wait}:\n\
         \x20     textmsg(\"physical-agent: no targets came\")\n\
         \x20     halt\n\
         \x20   end\n\
         \x20   sync()\n\
         \x20   counter = read_input_integer_register({b})\n\
         \x20 end\n\
         \x20 last = read_input_integer_register({b})\n\
         \x20 stale = 0\n\
         \x20 while True:\n\
         \x20   counter = read_input_integer_register({b})\n\
         \x20   if counter < 0:\n\
         \x20     textmsg(\"physical-agent: stop requested\")\n\
         \x20     break\n\
         \x20   end\n\
         \x20   write_output_integer_register({b}, counter)\n\
         \x20   if counter == last:\n\
         \x20     stale = stale + 1\n\
         \x20   else:\n\
         \x20     stale = 0\n\
         \x20     last = counter\n\
         \x20   end\n\
         \x20   if stale >= {watchdog}:\n\
         \x20     textmsg(\"physical-agent: targets stopped arriving\")\n\
         \x20     break\n\
         \x20   end\n\
         \x20   q = [{q}]\n\
         \x20   servoj(q, 0, 0, {period}, {lookahead}, {gain})\n\
         \x20 end\n\
         \x20 stopj({decel})\n\
         end\n",
        start_wait = s.start_wait_cycles,
        watchdog = s.watchdog_cycles,
        q = q.join(", "),
        period = PERIOD_S,
        lookahead = s.lookahead_s,
        gain = s.gain,
        decel = s.stop_deceleration_rad_s2,
    )
}
