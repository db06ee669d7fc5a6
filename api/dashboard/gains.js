// hushtune dashboard: the 15 gains' loops and units, shared by the gains panel, the trial table
// and the parallel coordinates.
//
// The gains in vector order (hushtune.names.GAIN_NAMES), with the loop each belongs to and its
// unit, from what the loop maps (sim/assets/gains_and_bounds.json "loops"): Kp is output per
// error, Ki output per (error x s), Kd output per (error / s).
export const GAIN_NAMES = ["pos", "alt", "att", "hsp", "vsp"].flatMap((l) => ["kp", "ki", "kd"].map((k) => `${k}_${l}`));
export const LOOPS = {
  pos: ["position → horizontal velocity", "m", "m/s"], alt: ["altitude → vertical velocity", "m", "m/s"],
  att: ["roll/pitch attitude → body moments", "rad", "N·m"], hsp: ["horizontal speed → roll/pitch", "m/s", "rad"],
  vsp: ["vertical speed → thrust correction", "m/s", "N"],
};
export function gainUnit(term, loop) {
  const [, i, o] = LOOPS[loop];
  const den = i.includes("/") ? `(${i})` : i;
  if (i === "m" && o === "m/s") return { kp: "1/s", ki: "1/s²", kd: "1 (dimensionless)" }[term];
  if (term === "kp") return `${o}/${den}`;
  if (term === "ki") return `${o}/(${i}·s)`;
  return `${o}·s/${den}`;
}
// "kp_pos [1/s]": a gain's name with its unit, for axis labels.
export function gainLabel(name) {
  const [term, loop] = name.split("_");
  if (!LOOPS[loop]) return name;
  const u = gainUnit(term, loop);
  return `${name} [${u === "1 (dimensionless)" ? "–" : u}]`;
}
