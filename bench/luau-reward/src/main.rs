//! The paper's final 3v1 reward (knowledge/rewards/final_3v1.rhai) written in
//! Luau and run sandboxed through mlua, with the state as userdata: the
//! measurement behind the reward-language question of issue 4. Run with
//! `cargo run --release` in this folder (pin it: `taskset -c 0`).

use mlua::{Function, Lua, Table, UserData, UserDataMethods};
use std::time::Instant;

/// The slice of the state this reward reads.
#[derive(Clone)]
struct S { p: [[f64;2];3], pp: [[f64;2];3], e: [f64;2], pe: [f64;2], captures: i64 }

impl UserData for S {
    fn add_methods<M: UserDataMethods<Self>>(m: &mut M) {
        m.add_method("closing", |_, s, (i, _j): (usize, usize)| {
            let b = (s.pp[i][0]-s.pe[0]).hypot(s.pp[i][1]-s.pe[1]);
            let a = (s.p[i][0]-s.e[0]).hypot(s.p[i][1]-s.e[1]);
            Ok(b - a)
        });
        m.add_method("angle_around", |_, s, (_j, i): (usize, usize)| Ok((s.p[i][1]-s.e[1]).atan2(s.p[i][0]-s.e[0])));
        m.add_method("n_pursuers", |_, _s, ()| Ok(3));
        m.add_method("captures_now", |_, s, ()| Ok(s.captures));
    }
}

fn main() -> mlua::Result<()> {
    let lua = Lua::new();
    lua.sandbox(true)?;
    lua.load(r#"
function reward(s)
  local n = s:n_pursuers()
  local distance, theta = {}, {}
  for i = 0, n - 1 do
    distance[i + 1] = 5.0 * s:closing(i, 0)
    theta[i + 1] = s:angle_around(0, i)
  end
  local target = math.cos(2 * math.pi / 3)
  local lambda = 0.0
  for i = 1, n do
    for j = i + 1, n do
      lambda = lambda + math.abs(math.cos(math.abs(theta[i] - theta[j])) - target)
    end
  end
  return { distance = distance, surround = 20 * math.exp(-2 * lambda), capture = 250 * s:captures_now(), time = -0.1 }
end
"#).exec()?;
    let f: Function = lua.globals().get("reward")?;
    let s = S { p: [[0.1,0.2],[0.5,-0.3],[-0.4,0.1]], pp: [[0.12,0.21],[0.52,-0.31],[-0.41,0.12]], e: [0.0,0.0], pe: [0.01,0.0], captures: 0 };
    let mut acc = 0.0;
    let n = 200_000;
    for _ in 0..10_000 { let t: Table = f.call(s.clone())?; acc += t.get::<f64>("surround")?; }
    let start = Instant::now();
    for _ in 0..n {
        let t: Table = f.call(s.clone())?;
        acc += t.get::<f64>("surround")?;
        let d: Table = t.get("distance")?;
        for i in 1..=3 { acc += d.get::<f64>(i)?; }
    }
    println!("luau: {:.2} us per call (incl. reading results) {}", start.elapsed().as_secs_f64() * 1e6 / n as f64, acc > 0.0);
    Ok(())
}
