// What the map draws, from the state: the robots (live, or the replay's poses), the regions, plans,
// trash and mothership of the selected mission, of the running missions or of the draft.
import { bboxOf } from './map.js';
import { state, colorOf, missionIdOf, robotPoints } from './state.js';
import { $ } from './ui.js';
import { mothershipInput } from './drafting.js';

// The scene for MapView.draw.
export function buildScene(view) {
  const { replay, draft, draftPlan, selectedMission, trashGrid, robots: fleet, runWaypoints } = state;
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
      robots.push({
        robot_id: id, x: d.x, y: d.y, theta: d.theta, l_d: d.l_d, lookahead: d.mode === 'idle' ? null : d.lookahead, target,
        color: r.color, trail: r.trail, lost: d.health === 'lost' || d.mode === 'link_lost', mode: d.mode,
      });
    }
  }
  const scene = {
    robots, selected: state.selectedRobot, showTrails: $('show-trails').checked, showLookahead: $('show-lookahead').checked,
    plans: [], regions: [], trashGrid: null, mothership: null, maxDensity: 0,
  };
  const sel = selectedMission && state.missionDetails.get(replay ? replay.missionId : selectedMission);
  if (sel) {
    scene.regions = sel.map?.regions || [];
    scene.mothership = sel.mothership;
    if (sel.plan) scene.plans.push({ plan: sel.plan, colorOf });
    if (!replay && trashGrid && trashGrid.missionId === selectedMission) scene.trashGrid = trashGrid;
  } else if (!draft) {
    for (const m of state.missions) {
      if (m.status !== 'running') continue;
      const d = state.missionDetails.get(missionIdOf(m));
      if (!d) continue;
      scene.regions.push(...(d.map?.regions || []));
      if (d.plan) scene.plans.push({ plan: d.plan, colorOf });
      scene.mothership ||= d.mothership;
    }
  }
  if (draft) {
    const pm = draft.preview || draft.map;
    if (!draft.fromPolygon) scene.regions = [...scene.regions, ...pm.regions];
    if (draftPlan) scene.plans.push({ plan: draftPlan, colorOf, draft: true });
    scene.mothership = pm.mothership;
  }
  if (view.draft && view.draftClosed) scene.regions = [...scene.regions, { polygon: view.draft, holes: [], density_kg_per_m2: Number($('density').value) }];
  scene.mothership ||= mothershipInput();
  for (const r of scene.regions) scene.maxDensity = Math.max(scene.maxDensity, r.density_kg_per_m2 || 0);
  if (scene.trashGrid) scene.maxDensity = Math.max(scene.maxDensity, scene.trashGrid.maxDensity);
  return scene;
}

// Frames the robots, the running missions' regions, the draft and its plan, and the mothership.
export function fitAll(view) {
  const regions = [];
  for (const d of state.missionDetails.values()) if (d.status === 'running' || d.missionId === state.selectedMission) regions.push(...(d.map?.regions || []));
  if (state.draft?.preview) regions.push(...state.draft.preview.regions);
  view.fit(bboxOf({ regions, plan: state.draftPlan, points: robotPoints(), ms: mothershipInput() }), 50);
}
