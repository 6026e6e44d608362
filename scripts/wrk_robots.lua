-- wrk script: GET /api/v1/robots/{id} over the ids r1..rN (N from the environment, default 200)
local n = tonumber(os.getenv("ROBOTS") or "200")
local i = 0
request = function()
  i = i % n + 1
  return wrk.format("GET", "/api/v1/robots/r" .. i)
end
