// What the map draws, from the state: the robots (live, or the replay's poses), the regions, plans,
// trash and mothership of the selected mission, of the running missions or of the draft. A mission's
// regions, trash and lanes are drawn moved by its drift (drift_m: where its trash has gone with the
// water since it was planned); the mothership, each run's first and last waypoint, and the robots
// stay over ground.
import { bboxOf, drifts } from './map.js';
import { state, colorOf, missionIdOf, robotPoints, driftNow } from './state.js';
import { $ } from './ui.js';
import { mothershipInput } from './drafting.js';

// The scene for MapView.draw.
export function buildScene(view) {
  const { replay, draft, draftPlan, selectedMission, trashGrid, robots: fleet, runWaypoints, runMission } = state;
  const now = performance.now();
  const robots = [];
  if (replay) {
    for (const [id, [x, y, theta]] of replay.poses)
      robots.push({ robot_id: id, x, y, theta, color: colorOf(id), trail: replay.trails.get(id), lost: false, lookahead: null, target: null, l_d: 0 });
  } else {
    for (const id of state.robotOrder) {
      const r = fleet.get(id);
      const d = r.d;
      if (!d) continue;
      const wps = d.run_id != null ? runWaypoints.get(d.run_id) : null;
      const target = wps && d.waypoint_index < wps.length && d.waypoint_count ? wps[d.waypoint_index] : null;
      // the target waypoint moves with its mission's trash, unless it is home
      const dr = target && drifts(d.waypoint_index, wps.length) ? driftNow(runMission.get(d.run_id), now) : null;
      robots.push({
        robot_id: id, x: d.x, y: d.y, theta: d.theta, l_d: d.l_d, lookahead: d.mode === 'idle' ? null : d.lookahead, target,
        tdx: dr ? dr[0] : 0, tdy: dr ? dr[1] : 0,
        color: r.color, trail: r.trail, lost: d.health === 'lost' || d.mode === 'link_lost', mode: d.mode,
      });
    }
  }
  const scene = {
    robots, selected: state.selectedRobot, showTrails: $('show-trails').checked, showLookahead: $('show-lookahead').checked,
    // regionSets: [{regions, dx, dy}], one per mission (moved by its drift) and one for the draft
    plans: [], regionSets: [], trashGrid: null, trashDx: 0, trashDy: 0, mothership: null, maxDensity: 0,
    nearMisses: replay ? [] : state.nearMisses, // near_miss events, marked where they happened
  };
  const selId = replay ? replay.missionId : selectedMission;
  const sel = selectedMission && state.missionDetails.get(selId);
  if (sel) {
    const [dx, dy] = driftNow(selId, now) || [0, 0];
    scene.regionSets.push({ regions: sel.map?.regions || [], dx, dy });
    scene.mothership = sel.mothership;
    if (sel.plan) scene.plans.push({ plan: sel.plan, colorOf, dx, dy });
    if (!replay && trashGrid && trashGrid.missionId === selectedMission) {
      scene.trashGrid = trashGrid;
      scene.trashDx = dx;
      scene.trashDy = dy;
    }
  } else if (!draft) {
    for (const m of state.missions) {
      if (m.status !== 'running') continue;
      const id = missionIdOf(m);
      const d = state.missionDetails.get(id);
      if (!d) continue;
      const [dx, dy] = driftNow(id, now) || [0, 0];
      if (d.map?.regions?.length) scene.regionSets.push({ regions: d.map.regions, dx, dy });
      if (d.plan) scene.plans.push({ plan: d.plan, colorOf, dx, dy });
      scene.mothership ||= d.mothership;
    }
  }
  const still = []; // the draft's regions: where they are drawn
  if (draft) {
    const pm = draft.preview || draft.map;
    if (!draft.fromPolygon) still.push(...pm.regions);
    if (draftPlan) scene.plans.push({ plan: draftPlan, colorOf, draft: true });
    scene.mothership = pm.mothership;
  }
  if (view.draft && view.draftClosed) still.push({ polygon: view.draft, holes: [], density_kg_per_m2: Number($('density').value) });
  if (still.length) scene.regionSets.push({ regions: still, dx: 0, dy: 0 });
  scene.mothership ||= mothershipInput();
  for (const set of scene.regionSets) for (const r of set.regions) scene.maxDensity = Math.max(scene.maxDensity, r.density_kg_per_m2 || 0);
  if (scene.trashGrid) scene.maxDensity = Math.max(scene.maxDensity, scene.trashGrid.maxDensity);
  return scene;
}

// Frames the robots, the running missions' regions (where they have drifted to), the draft and its
// plan, and the mothership.
export function fitAll(view) {
  const points = robotPoints();
  const now = performance.now();
  for (const [id, d] of state.missionDetails) {
    if (d.status !== 'running' && id !== state.selectedMission) continue;
    const b = bboxOf({ regions: d.map?.regions || [], drift: driftNow(id, now) });
    if (b) points.push([b[0], b[1]], [b[2], b[3]]);
  }
  const regions = state.draft?.preview ? state.draft.preview.regions : [];
  view.fit(bboxOf({ regions, plan: state.draftPlan, points, ms: mothershipInput() }), 50);
}
