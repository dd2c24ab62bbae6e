// A linear plant's animation: the CSTR preset (a model in deviation variables around the
// reactor's operating point) is drawn as the reactor (plants/cstr.js) in absolute units, each
// value offset + scale * deviation as the plant declares (plant info "absolute",
// plants/linear/spec.py); every other model gets the generic gauges.
import reactor from "/modules/plant/cstr/animation.js";

export default function create(root, ctx) {
  const absolute = ctx.plant?.absolute;
  if (!absolute?.length) return ctx.gauges(root);
  const map = Object.fromEntries(absolute.map((a) => [a.name, a]));
  const abs = (a, v) => (Number.isFinite(v) ? a.offset + a.scale * v : undefined);
  // The reactor's ranges in absolute units (its colours and the valve's opening use them).
  const variables = {};
  for (const v of Object.values(ctx.variables ?? {})) {
    const a = map[v.name];
    if (!a || variables[a.as]) continue;
    variables[a.as] = { ...v, name: a.as, range: v.range.map((x) => abs(a, x)) };
  }
  const inner = reactor(root, { ...ctx, variables });
  return {
    update(values, state) {
      const v = values ?? {};
      const out = { t: v.t };
      for (const a of absolute) if (!(a.as in out) || a.name === a.as) out[a.as] = abs(a, v[a.name]);
      // The level's set point: the loop whose PV is drawn as the level.
      for (const l of ctx.loops(state)) if (map[l.pv]?.as === "h") out.r_h = abs(map[l.pv], v[l.r]);
      // The feed: the nominal inlet flow (the outflow's, at the steady state) plus dF0.
      inner.update(out, { ...state, plant_params: { F0: map.F?.offset ?? 0.1 } });
    },
    destroy() { inner.destroy?.(); },
  };
}
