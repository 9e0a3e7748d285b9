-- depthhold-watchdog.lua: the fins' safety net on the autopilot (ArduPilot Lua scripting).
--
-- MAV_CMD_DO_SET_SERVO has no timeout in ArduSub: if the companion computer running depthhold
-- dies, the stern plane stays where it was. This script watches depthhold (component DHW_COMPID
-- of this vehicle's system): when nothing at all has come from it for DHW_TIMEOUT ms (it sends
-- a HEARTBEAT every second and its fin commands at least that often while it steers), every
-- output it has driven goes to SERVOn_TRIM and a STATUSTEXT says so. When it speaks again its
-- commands move the outputs as before.
--
-- It also receives the fin commands of DH_OUT_MODE 2: one SET_ACTUATOR_CONTROL_TARGET per
-- control tick, in depthhold's own convention (group_mlx 200; controls[1..3] = the stern-plane,
-- rudder and propeller PWM in microseconds, controls[4..6] = their output numbers, 1-based,
-- 0 = not driven), applied as overrides that lapse by themselves after DHW_TIMEOUT ms, so even
-- a stopped script cannot leave a fin deflected. One message per tick instead of three
-- COMMAND_LONGs and three COMMAND_ACKs.
--
-- Install: SCR_ENABLE 1, copy this file to the autopilot's APM/scripts/ (MAVFTP, or the SD
-- card), reboot. Parameters (created by the script): DHW_ENABLE 1, DHW_TIMEOUT 1500 ms,
-- DHW_COMPID 192.
--
-- Messages are decoded here from ArduPilot's mavlink_message_t as scripting passes it:
-- header bytes 1..12 (len at 4, sysid at 8, compid at 9, msgid at 10..12), payload from 13,
-- fields in MAVLink's wire order (largest type first). Fields beyond the received length are 0.

local PARAM_TABLE_KEY = 87
local PARAM_PREFIX = "DHW_"
local LOOP_MS = 10

local MSG_HEARTBEAT = 0
local MSG_COMMAND_LONG = 76
local MSG_SET_ACTUATOR_CONTROL_TARGET = 139
local CMD_DO_SET_SERVO = 183
local DEPTHHOLD_GROUP = 200

local SEVERITY_CRITICAL = 2
local SEVERITY_INFO = 6

assert(param:add_table(PARAM_TABLE_KEY, PARAM_PREFIX, 3), "DHW: cannot add its parameter table")
assert(param:add_param(PARAM_TABLE_KEY, 1, "ENABLE", 1), "DHW: cannot add DHW_ENABLE")
assert(param:add_param(PARAM_TABLE_KEY, 2, "TIMEOUT", 1500), "DHW: cannot add DHW_TIMEOUT")
assert(param:add_param(PARAM_TABLE_KEY, 3, "COMPID", 192), "DHW: cannot add DHW_COMPID")

mavlink:init(10, 3)
mavlink:register_rx_msgid(MSG_HEARTBEAT)
mavlink:register_rx_msgid(MSG_COMMAND_LONG)
mavlink:register_rx_msgid(MSG_SET_ACTUATOR_CONTROL_TARGET)

local last_heard_ms = nil -- when depthhold was last heard from
local driven = {}         -- output numbers (1-based) depthhold has commanded
local tripped = false     -- outputs put at trim, waiting for depthhold to return

local function now_ms()
  return millis():toint()
end

local function trim_of(output)
  return param:get("SERVO" .. output .. "_TRIM") or 1500
end

-- A field of `kind` (string.unpack format) at payload byte `offset` (0-based), 0 when the
-- received payload is shorter than the field's end.
local function field(msg, kind, offset, size)
  local len = string.byte(msg, 4) or 0
  if offset + size > len or #msg < 12 + offset + size then
    return 0
  end
  return (string.unpack(kind, msg, 13 + offset))
end

local function put_at_trim()
  for output, _ in pairs(driven) do
    SRV_Channels:set_output_pwm_chan(output - 1, trim_of(output))
  end
end

local function on_set_servo(msg)
  if field(msg, "<H", 28, 2) ~= CMD_DO_SET_SERVO then
    return
  end
  local output = math.floor(field(msg, "<f", 0, 4) + 0.5)
  if output >= 1 and output <= 32 then
    driven[output] = true
  end
end

local function on_actuator_target(msg, timeout)
  if field(msg, "<B", 40, 1) ~= DEPTHHOLD_GROUP then
    return
  end
  for i = 0, 2 do
    local pwm = field(msg, "<f", 8 + 4 * i, 4)
    local output = math.floor(field(msg, "<f", 8 + 4 * (i + 3), 4) + 0.5)
    if output >= 1 and output <= 32 and pwm == pwm and pwm >= 800 and pwm <= 2200 then
      if not driven[output] then
        -- What the output returns to when an override lapses.
        SRV_Channels:set_output_pwm_chan(output - 1, trim_of(output))
        driven[output] = true
      end
      SRV_Channels:set_output_pwm_chan_timeout(output - 1, math.floor(pwm + 0.5), timeout)
    end
  end
end

local function update()
  if param:get(PARAM_PREFIX .. "ENABLE") ~= 1 then
    return update, 100
  end
  local timeout = math.max(50, math.floor(param:get(PARAM_PREFIX .. "TIMEOUT") or 1500))
  local compid = param:get(PARAM_PREFIX .. "COMPID") or 192
  local sysid = param:get("MAV_SYSID") or param:get("SYSID_THISMAV") or 1
  while true do
    local msg = mavlink:receive_chan()
    if msg == nil then
      break
    end
    if #msg >= 12 and string.byte(msg, 8) == sysid and string.byte(msg, 9) == compid then
      last_heard_ms = now_ms()
      local id = string.unpack("<I3", msg, 10)
      if id == MSG_COMMAND_LONG then
        on_set_servo(msg)
      elseif id == MSG_SET_ACTUATOR_CONTROL_TARGET then
        on_actuator_target(msg, timeout)
      end
      if tripped then
        tripped = false
        gcs:send_text(SEVERITY_INFO, "DHW: depthhold is back: fins are its again")
      end
    end
  end
  if last_heard_ms and not tripped and now_ms() - last_heard_ms > timeout then
    tripped = true
    put_at_trim()
    gcs:send_text(SEVERITY_CRITICAL,
      string.format("DHW: depthhold silent %d ms: fins and propeller at trim", timeout))
  end
  return update, LOOP_MS
end

gcs:send_text(SEVERITY_INFO, "DHW: depthhold watchdog running")
return update, LOOP_MS
