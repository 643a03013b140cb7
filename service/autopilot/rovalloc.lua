-- rovalloc.lua: the thrust-allocation daemon's commands, applied on ArduSub with an expiry.
--
-- The contract is docs/autopilot-script.md. In short: the daemon (system RVA_SYSID or MAV_SYSID,
-- component RVA_COMPID) sends RC_CHANNELS_OVERRIDE whose chanN_raw is the PWM of servo output N.
-- Each valid frame is applied with SRV_Channels:set_output_pwm_chan_timeout(N - 1, pwm,
-- RVA_HOLD_MS), so that while the daemon lives the outputs follow it, and when its frames stop
-- (SIGKILL, a hang, a dead companion, a cut tether) every output it drove returns within the hold
-- to RVA_FALLBACK: neutral, held by this script, or ArduSub's own mixer. If this script dies, its
-- last hold lapses and ArduSub drives the outputs again, which fails safe as well.
--
-- Runs on ArduPilot's embedded Lua 5.3. Uses only math, string and a few base functions, because
-- the scripting sandbox offers no more; every integer handed to a binding is a Lua integer,
-- because the bindings refuse floats with a fraction.

local SCRIPT_NAME = 'rovalloc.lua'
local SCRIPT_VERSION = 1

-- 5 ms: a frame reaches its outputs at most one period after it arrives (measured in SITL: in
-- the same 5 ms telemetry sample as through ArduSub's own override path), and the receive queue
-- is drained long before it can fill at the daemon's 50 Hz. SITL ran 170-200 runs/s at this
-- period; each run costs a few hundred VM instructions when nothing is queued.
local LOOP_MS = 5

-- ArduPilot queues at most 25 messages for scripts, and a full queue drops the message that
-- arrives (AP_Scripting::handle_message), which would be the newest: keep it deep.
local QUEUE_DEPTH = 25
local MSG_ID_RC_CHANNELS_OVERRIDE = 70
-- Frames of ours checked in one run at most (see step()); the daemon sends one per 20 ms.
local MAX_JUDGED = 8

-- Outputs the contract addresses (chan1..16_raw); 17 and 18 must stay unused.
local OUTPUTS = 16
-- A 0, 65534 or 65535 in chanN_raw means "no command for output N".
local NO_COMMAND_MAX = 65534
local UNUSED = 65535

-- Take an output over with the fallback this long before our own hold on it runs out, so that
-- ArduSub's mixer never gets a loop in between. Two loop periods and some scheduling jitter.
local TAKEOVER_MARGIN_MS = 20

local FALLBACK_NEUTRAL = 0
local FALLBACK_AUTOPILOT = 1

local MAV_SEVERITY_CRITICAL = 2
local MAV_SEVERITY_WARNING = 4
local MAV_SEVERITY_INFO = 6

-- Statustexts of one kind at most once per second: a ground station drowning in text hides the
-- one that matters.
local TEXT_INTERVAL_MS = 1000
local REPORT_INTERVAL_MS = 1000

-- A scripting parameter table key is global to the vehicle; this one is ours.
local PARAM_TABLE_KEY = 91
local PARAM_PREFIX = 'RVA_'

-- name, default, lowest and highest value the script accepts (a value outside, or NaN, is
-- replaced by the default and reported: the parameters come from a ground station).
local PARAMS = {
    {name = 'VER', default = SCRIPT_VERSION},
    {name = 'SYSID', default = 0, lo = 0, hi = 255},
    {name = 'COMPID', default = 191, lo = 1, hi = 255},
    {name = 'HOLD_MS', default = 200, lo = 20, hi = 1000},
    {name = 'FALLBACK', default = FALLBACK_NEUTRAL, lo = FALLBACK_NEUTRAL, hi = FALLBACK_AUTOPILOT},
    {name = 'PWM_MIN', default = 1100, lo = 500, hi = 2500},
    {name = 'PWM_MAX', default = 1900, lo = 500, hi = 2500},
    {name = 'NEUTRAL', default = 1500, lo = 500, hi = 2500},
    {name = 'OUT_MASK', default = 63, lo = 0, hi = 65535},
}

-- RC_CHANNELS_OVERRIDE as MAVLink 2 lays it out: chan1..8_raw, target_system, target_component,
-- then the extensions chan9..18_raw. 38 bytes at most; a sender drops trailing zero bytes.
local PAYLOAD_FORMAT = '<I2I2I2I2I2I2I2I2BBI2I2I2I2I2I2I2I2I2I2'
local PAYLOAD_LEN = 38
local ZEROS = string.rep('\0', PAYLOAD_LEN)
-- The message string is ArduPilot's mavlink_message_t: checksum (2 bytes), magic, len,
-- incompat_flags, compat_flags, seq, sysid, compid, msgid (3 bytes), then the payload.
local HEADER_FORMAT = '<BBBBBBBI3'
local HEADER_AT = 3
local PAYLOAD_AT = 13
local MAGIC_V2 = 0xFD

-- ArduPilot builds its Lua with LUA_32BITS: integers are 32-bit and wrap, so no constant may
-- need more (0x100000000 is 0 there), and millis():toint() turns negative after 2^31 ms. The
-- difference of two such readings, masked to 32 bits, is the time between them on a 32-bit and
-- on a 64-bit Lua alike; negative only on a 32-bit one, for 2^31 ms and more.
local function since(now, then_ms)
    local elapsed = (now - then_ms) & 0xFFFFFFFF
    if elapsed < 0 then
        return math.maxinteger
    end
    return elapsed
end
-- A STATUSTEXT carries 50 characters; longer text would arrive cut or in chunks.
local TEXT_MAX = 50

local function text(severity, message)
    gcs:send_text(severity, string.sub(message, 1, TEXT_MAX))
end

local function fail(message)
    text(MAV_SEVERITY_CRITICAL, SCRIPT_NAME .. ': ' .. message)
    error(message, 0)
end

-- Without these bindings (ArduSub before 4.5) the script can do nothing safely: say so and stop.
for _, name in ipairs({'gcs', 'param', 'Parameter', 'mavlink', 'SRV_Channels', 'millis'}) do
    if _ENV[name] == nil then
        error(SCRIPT_NAME .. ' needs the ' .. name .. ' binding (ArduSub 4.5 or later)', 0)
    end
end

-- Parameters ----------------------------------------------------------------------------------

if not param:add_table(PARAM_TABLE_KEY, PARAM_PREFIX, #PARAMS) then
    fail('param table ' .. PARAM_TABLE_KEY .. ' taken')
end
for index, p in ipairs(PARAMS) do
    if not param:add_param(PARAM_TABLE_KEY, index, p.name, p.default) then
        fail('cannot add ' .. PARAM_PREFIX .. p.name)
    end
    p.full_name = PARAM_PREFIX .. p.name
    p.handle = Parameter()
    if not p.handle:init(p.full_name) then
        fail('cannot bind ' .. p.full_name)
    end
    PARAMS[p.name] = p
end

-- The daemon reads RVA_VER to know which script it talks to; a value saved by an older script
-- must not survive this one's start.
PARAMS.VER.handle:set(SCRIPT_VERSION)

-- ArduPilot 4.7 calls the vehicle's system id MAV_SYSID; ArduSub 4.5 calls it SYSID_THISMAV.
local sysid_param = Parameter()
if not sysid_param:init('MAV_SYSID') and not sysid_param:init('SYSID_THISMAV') then
    sysid_param = nil
end

local last_text_ms = {}

-- A statustext of `kind` unless one went out less than a second ago.
local function limited_text(kind, now, severity, message)
    local last = last_text_ms[kind]
    if last ~= nil and since(now, last) < TEXT_INTERVAL_MS then
        return
    end
    last_text_ms[kind] = now
    text(severity, SCRIPT_NAME .. ': ' .. message)
end

-- The integer value of a parameter, or its default when it is missing, NaN, fractional beyond a
-- float's rounding, or outside what the script accepts.
local function read_int(p, now)
    local value = p.handle:get()
    if type(value) == 'number' then
        value = math.floor(value + 0.5)
        if math.type(value) == 'integer' and value >= p.lo and value <= p.hi then
            return value
        end
    end
    limited_text(p.full_name, now, MAV_SEVERITY_WARNING, p.full_name .. ' bad, using ' .. p.default)
    return p.default
end

local function read_config(now)
    local cfg = {
        compid = read_int(PARAMS.COMPID, now),
        hold_ms = read_int(PARAMS.HOLD_MS, now),
        fallback = read_int(PARAMS.FALLBACK, now),
        pwm_min = read_int(PARAMS.PWM_MIN, now),
        pwm_max = read_int(PARAMS.PWM_MAX, now),
        neutral = read_int(PARAMS.NEUTRAL, now),
        mask = read_int(PARAMS.OUT_MASK, now),
        mav_sysid = nil,
    }
    if cfg.pwm_min > cfg.pwm_max then
        limited_text('range', now, MAV_SEVERITY_WARNING, 'RVA_PWM_MIN > MAX, using defaults')
        cfg.pwm_min, cfg.pwm_max = PARAMS.PWM_MIN.default, PARAMS.PWM_MAX.default
    end
    if sysid_param ~= nil then
        local id = sysid_param:get()
        if type(id) == 'number' and id >= 1 and id <= 255 then
            cfg.mav_sysid = math.floor(id)
        end
    end
    if cfg.mav_sysid == nil then
        limited_text('sysid', now, MAV_SEVERITY_WARNING, 'no MAV_SYSID, ignoring all frames')
    end
    local sysid = read_int(PARAMS.SYSID, now)
    if sysid == 0 then
        sysid = cfg.mav_sysid
    end
    cfg.sysid = sysid
    -- Our command on an output becomes the fallback's this long after it was written.
    cfg.takeover_ms = math.max(cfg.hold_ms - TAKEOVER_MARGIN_MS, cfg.hold_ms // 2)
    return cfg
end

-- Frames --------------------------------------------------------------------------------------

-- Whether a queued message is an RC_CHANNELS_OVERRIDE from our sender; its magic, payload
-- length and sequence number when it is. Cheap, because every queued message goes through it.
local function from_us(msg, cfg)
    if type(msg) ~= 'string' or #msg < PAYLOAD_AT - 1 then
        return false
    end
    local magic, len, _, _, seq, sysid, compid, msgid = string.unpack(HEADER_FORMAT, msg, HEADER_AT)
    if msgid ~= MSG_ID_RC_CHANNELS_OVERRIDE or sysid ~= cfg.sysid or compid ~= cfg.compid then
        return false
    end
    return true, magic, len, seq
end

local IGNORED, REFUSED, VALID = 1, 2, 3

-- What to make of one frame from our sender: IGNORED (meant for another vehicle), REFUSED with
-- the reason, or VALID with {output = pwm} of what it commands.
local function judge(msg, magic, len, cfg)
    -- Read no byte past the payload's length: the rest of the struct is not this frame's.
    local n = math.min(len, PAYLOAD_LEN, #msg - PAYLOAD_AT + 1)
    local body = string.sub(msg, PAYLOAD_AT, PAYLOAD_AT + n - 1) .. string.sub(ZEROS, 1, PAYLOAD_LEN - n)
    local v = {string.unpack(PAYLOAD_FORMAT, body)}
    -- v[1..8] = chan1..8, v[9] = target_system, v[10] = target_component, v[11..20] = chan9..18
    if v[9] ~= cfg.mav_sysid or v[10] > 1 then
        return IGNORED
    end
    if magic ~= MAGIC_V2 then
        return REFUSED, 'MAVLink 1 frame'
    end
    if (v[19] ~= 0 and v[19] ~= UNUSED) or (v[20] ~= 0 and v[20] ~= UNUSED) then
        return REFUSED, 'chan17/18 set'
    end
    local mask, lo, hi = cfg.mask, cfg.pwm_min, cfg.pwm_max
    local commands = {}
    for out = 1, OUTPUTS do
        local pwm = v[out <= 8 and out or out + 2]
        if pwm ~= 0 and pwm < NO_COMMAND_MAX then
            if (mask >> (out - 1)) & 1 == 0 then
                return REFUSED, 'out' .. out .. ' not in RVA_OUT_MASK'
            end
            if pwm < lo or pwm > hi then
                return REFUSED, 'out' .. out .. ' ' .. pwm .. ' not ' .. lo .. '-' .. hi
            end
            commands[out] = pwm
        end
    end
    return VALID, commands
end

-- Outputs -------------------------------------------------------------------------------------

-- Per output ever commanded: when the daemon last commanded it, when the script last wrote it,
-- and what it wrote.
local commanded_ms = {}
local written_ms = {}
local written_pwm = {}

local counts = {rx = 0, bad = 0, ignored = 0, old = 0}
local last_valid_ms = nil
-- The sequence number of the frame applied last. The daemon's frames carry its link's MAVLink
-- sequence number (one up per frame it sends there); a frame is newer when (seq - applied) mod
-- 256 is in 1..127. A link that reorders or duplicates (a serial radio, a second route) would
-- otherwise take the outputs back to an older command. Forgotten when the commands lapse: a
-- restarted daemon's counter starts anywhere, and its first frame must be taken.
local applied_seq = nil
local NEWER_SPAN = 127
local lapsed = false
local last_report_ms = nil

local function write(out, pwm, now, cfg)
    SRV_Channels:set_output_pwm_chan_timeout(out - 1, pwm, cfg.hold_ms)
    written_ms[out] = now
    written_pwm[out] = pwm
end

local function apply(commands, now, cfg)
    for out = 1, OUTPUTS do
        local pwm = commands[out]
        if pwm ~= nil then
            write(out, pwm, now, cfg)
            commanded_ms[out] = now
        end
    end
end

-- Outputs whose last command is older than the takeover time go to the fallback: neutral is
-- held (and refreshed) by the script; 'autopilot' means writing nothing, so our hold runs out.
-- An output taken out of RVA_OUT_MASK is no longer the script's to drive, neutral or not.
local function fall_back(now, cfg)
    if cfg.fallback ~= FALLBACK_NEUTRAL then
        return
    end
    for out = 1, OUTPUTS do
        local t = commanded_ms[out]
        if t ~= nil and since(now, t) >= cfg.takeover_ms
                and (cfg.mask >> (out - 1)) & 1 == 1
                and (written_pwm[out] ~= cfg.neutral
                     or since(now, written_ms[out]) >= cfg.takeover_ms) then
            write(out, cfg.neutral, now, cfg)
        end
    end
end

local function report(now, cfg)
    if last_valid_ms ~= nil and not lapsed and since(now, last_valid_ms) >= cfg.takeover_ms then
        lapsed = true
        local what = cfg.fallback == FALLBACK_NEUTRAL and 'neutral' or 'to ArduSub'
        text(MAV_SEVERITY_CRITICAL, SCRIPT_NAME .. ': commands lapsed, ' .. what)
    end
    if last_report_ms == nil or since(now, last_report_ms) >= REPORT_INTERVAL_MS then
        last_report_ms = now
        gcs:send_named_float('RVA_RX', counts.rx)
        gcs:send_named_float('RVA_BAD', counts.bad)
        gcs:send_named_float('RVA_IGN', counts.ignored)
        gcs:send_named_float('RVA_OLD', counts.old)
    end
end

local function refuse(now, reason)
    counts.bad = counts.bad + 1
    limited_text('refused', now, MAV_SEVERITY_WARNING, 'refused: ' .. reason)
end

local function step()
    local now = millis():toint()
    local cfg = read_config(now)
    -- Drain what is queued. Every message is looked at cheaply; frames of ours that waited
    -- longer than a hold are stale (restarting the hold with them would extend a dead daemon's
    -- last command).
    local ours, magics, lens, seqs = {}, {}, {}, {}
    for _ = 1, QUEUE_DEPTH do
        local msg, _, received = mavlink:receive_chan()
        if msg == nil then
            break
        end
        local mine, magic, len, seq = from_us(msg, cfg)
        if not mine then
            counts.ignored = counts.ignored + 1
        elseif received ~= nil and since(now, received:toint()) >= cfg.takeover_ms then
            refuse(now, 'stale frame')
        else
            local k = #ours + 1
            ours[k], magics[k], lens[k], seqs[k] = msg, magic, len, seq
        end
    end
    if last_valid_ms ~= nil and since(now, last_valid_ms) >= cfg.takeover_ms then
        applied_seq = nil
    end
    -- Judge ours newest first; of the valid frames newer than the one applied last, the newest
    -- by sequence number is applied (the newest to arrive when none was applied yet). Older
    -- frames and copies are dropped unread (RVA_OLD). A whole check costs a few hundred VM
    -- instructions, and a run that exceeds SCR_VM_I_COUNT (10000 by default) unloads the
    -- script, so a flood beyond MAX_JUDGED frames in one run is refused unread.
    local newest, newest_seq, newest_ahead = nil, nil, -1
    for i = #ours, 1, -1 do
        if #ours - i >= MAX_JUDGED then
            refuse(now, i .. ' frames over ' .. MAX_JUDGED .. '/run')
            counts.bad = counts.bad + i - 1
            break
        end
        local ahead = 0
        if applied_seq ~= nil then
            ahead = (seqs[i] - applied_seq) & 0xFF
        end
        if applied_seq ~= nil and (ahead == 0 or ahead > NEWER_SPAN) then
            counts.old = counts.old + 1
        else
            local verdict, detail = judge(ours[i], magics[i], lens[i], cfg)
            if verdict == VALID then
                counts.rx = counts.rx + 1
                if ahead > newest_ahead then
                    newest, newest_seq, newest_ahead = detail, seqs[i], ahead
                end
            elseif verdict == REFUSED then
                refuse(now, detail)
            else
                counts.ignored = counts.ignored + 1
            end
        end
    end
    if newest ~= nil then
        applied_seq = newest_seq
        if last_valid_ms == nil then
            text(MAV_SEVERITY_INFO, SCRIPT_NAME .. ': commands received')
        elseif lapsed then
            text(MAV_SEVERITY_INFO, SCRIPT_NAME .. ': commands resumed')
        end
        lapsed = false
        last_valid_ms = now
        apply(newest, now, cfg)
    end
    fall_back(now, cfg)
    report(now, cfg)
end

-- A runtime error unloads a script for good, and an unloaded script drives nothing: then every
-- hold lapses to ArduSub. Safe, but the daemon's protection would be gone until a reboot, so an
-- error in one run is reported and the next run goes on.
local function update()
    local ok, err = pcall(step)
    if not ok then
        pcall(function()
            -- The chunk name ('./scripts/rovalloc.lua:') would take half of a STATUSTEXT.
            local why = string.gsub(tostring(err), '^[^:]*rovalloc%.lua:', 'line ', 1)
            limited_text('error', millis():toint(), MAV_SEVERITY_WARNING, 'error: ' .. why)
        end)
    end
    return update, LOOP_MS
end

mavlink:init(QUEUE_DEPTH, 1)
mavlink:register_rx_msgid(MSG_ID_RC_CHANNELS_OVERRIDE)
text(MAV_SEVERITY_INFO, SCRIPT_NAME .. ' ' .. SCRIPT_VERSION .. ' running')
if sysid_param == nil then
    text(MAV_SEVERITY_WARNING, SCRIPT_NAME .. ': no MAV_SYSID parameter')
end

return update, LOOP_MS
