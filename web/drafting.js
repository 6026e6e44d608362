// Drafting a mission: drawing a polygon on the map or dropping a map file, the form (density,
// mothership, fleet figures), Plan (POST /plan, open) and Dispatch (POST /missions).
import { post } from './api.js';
import { bboxOf } from './map.js';
import { state, rememberMissionMap, setDraft, setDraftPlan } from './state.js';
import { $, fmt, fmtTime, toast, showError } from './ui.js';

const FORM_INPUTS = ['density', 'ms-x', 'ms-y', 'intake-width', 'capacity', 'v-d', 'l-min', 'l-max', 'use-live-fleet'];

export function mothershipInput() {
  return [Number($('ms-x').value) || 0, Number($('ms-y').value) || 0];
}

// Display-only projection of a GeoJSON map around its mothership point (the server does the exact one).
function previewGeoJson(fc) {
  const feats = fc.features || [];
  const ms = feats.find((f) => f.geometry?.type === 'Point' && f.properties?.role === 'mothership') || feats.find((f) => f.geometry?.type === 'Point');
  const first = feats.find((f) => f.geometry?.type === 'Polygon');
  const [lon0, lat0] = ms ? ms.geometry.coordinates : first.geometry.coordinates[0][0];
  const R = 6378137, k = Math.PI / 180, c = Math.cos(lat0 * k);
  const p = ([lon, lat]) => [(lon - lon0) * k * R * c, (lat - lat0) * k * R];
  const regions = [];
  for (const f of feats) {
    const g = f.geometry;
    const polys = g?.type === 'Polygon' ? [g.coordinates] : g?.type === 'MultiPolygon' ? g.coordinates : [];
    for (const poly of polys) regions.push({ polygon: poly[0].map(p), holes: poly.slice(1).map((h) => h.map(p)), density_kg_per_m2: f.properties?.density_kg_per_m2 ?? 0 });
  }
  return { frame: 'local', mothership: [0, 0], regions };
}

// The body of /plan and /missions for the draft.
function requestBody() {
  const body = { map: state.draft.map };
  if ($('use-live-fleet').checked) {
    // fleet: an array of robot ids or RobotSpecs (the ids must be the mothership's robots)
    const up = state.robotOrder.map((id) => state.robots.get(id).d).filter((d) => d && d.health !== 'lost');
    if (up.length)
      body.fleet = up.map((d) => ({ id: d.robot_id, capacity_kg: Number($('capacity').value), intake_width_m: Number($('intake-width').value), v_d: Number($('v-d').value) }));
  }
  body.params = { l_min_m: Number($('l-min').value), l_max_m: Number($('l-max').value) };
  return body;
}

// Wires the form and the map's drafting; `missions` is the missions panel (refresh, select).
// Returns changed() (the map's polygon or the form changed) and loadMapFile(obj, name).
export function initDrafting({ view, missions }) {
  function changed() {
    $('draw-polygon').classList.toggle('active', view.drawing);
    $('draw-polygon').textContent = view.drawing ? 'Close polygon' : 'Draw polygon';
    $('draw-hint').hidden = !view.drawing;
    if (view.draft && view.draftClosed) {
      setDraft({
        fromPolygon: true,
        label: `polygon, ${view.draft.length} vertices`,
        map: {
          frame: 'local',
          mothership: mothershipInput(),
          regions: [{ polygon: view.draft.map(([x, y]) => [+x.toFixed(2), +y.toFixed(2)]), holes: [], density_kg_per_m2: Number($('density').value) }],
        },
      });
    } else if (view.drawing) setDraft(null);
    const { draft, draftPlan } = state;
    if (view.drawing) $('draft-info').textContent = `drawing: ${view.draft.length} vertices`;
    else if (draft) $('draft-info').textContent = `to plan: ${draft.label}`;
    else $('draft-info').textContent = 'Draw a polygon on the map or drop a GeoJSON / JSON map file.';
    $('plan-btn').disabled = !draft;
    $('dispatch-btn').disabled = !draft || !draftPlan;
    if (!draftPlan) $('plan-summary').textContent = '';
  }

  function clear() {
    setDraft(null);
    setDraftPlan(null);
  }

  function loadMapFile(obj, name = 'file') {
    view.cancelDraft();
    setDraftPlan(null);
    if (obj?.type === 'FeatureCollection') {
      const preview = previewGeoJson(obj);
      setDraft({ label: `${name} (GeoJSON, ${preview.regions.length} regions)`, map: obj, preview, fromPolygon: false });
    } else if (obj?.frame === 'local' && Array.isArray(obj.regions)) {
      setDraft({ label: `${name} (${obj.regions.length} regions)`, map: obj, preview: obj, fromPolygon: false });
    } else throw new Error('neither a GeoJSON FeatureCollection nor a local TrashMap');
    changed();
    view.fit(bboxOf({ regions: state.draft.preview.regions, ms: state.draft.preview.mothership }), 60);
  }

  $('draw-polygon').onclick = () => {
    if (view.drawing) view.closeDraft();
    else {
      clear();
      view.setDrawing(true);
    }
  };
  $('clear-draft').onclick = () => {
    view.cancelDraft();
    clear();
    changed();
  };
  for (const id of FORM_INPUTS)
    $(id).addEventListener('input', () => {
      setDraftPlan(null);
      changed();
    });

  $('plan-btn').onclick = async () => {
    if (!state.draft) return;
    $('plan-btn').disabled = true;
    try {
      setDraftPlan(await post('/api/v1/plan', requestBody(), { auth: false }));
      const t = state.draftPlan.totals || {};
      $('plan-summary').textContent =
        `plan: ${t.run_count} runs · ${t.lane_count} lanes · ${fmt(t.planned_trash_kg)} of ${fmt(t.trash_kg)} kg · area ${fmt(t.area_m2, 0)} m² · ` +
        `covered ${fmt((t.covered_fraction ?? 0) * 100)}% · length ${fmt(t.total_length_m, 0)} m · makespan ${fmtTime(t.makespan_s)}`;
    } catch (e) {
      setDraftPlan(null);
      showError(e);
    }
    $('plan-btn').disabled = !state.draft;
    $('dispatch-btn').disabled = !state.draft || !state.draftPlan;
  };

  $('dispatch-btn').onclick = async () => {
    if (!state.draft || !state.draftPlan) return;
    $('dispatch-btn').disabled = true;
    try {
      const res = await post('/api/v1/missions', requestBody());
      const id = res?.id ?? res?.mission_id;
      if (id != null) rememberMissionMap(id, state.draft.map);
      toast(`mission ${id} dispatched`, 'info');
      view.cancelDraft();
      clear();
      changed();
      await missions.refresh();
      if (id != null) missions.select(String(id));
    } catch (e) {
      showError(e);
      $('dispatch-btn').disabled = false;
    }
  };

  // file drop: a GeoJSON FeatureCollection is sent as is; a local TrashMap too
  const pane = $('map-pane');
  pane.addEventListener('dragover', (e) => {
    e.preventDefault();
    $('drop-hint').hidden = false;
  });
  pane.addEventListener('dragleave', () => ($('drop-hint').hidden = true));
  pane.addEventListener('drop', async (e) => {
    e.preventDefault();
    $('drop-hint').hidden = true;
    const f = e.dataTransfer?.files?.[0];
    if (!f) return;
    try {
      loadMapFile(JSON.parse(await f.text()), f.name);
    } catch (err) {
      toast(`${f.name}: ${err.message}`);
    }
  });

  return { changed, loadMapFile };
}
