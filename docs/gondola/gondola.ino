// Reference gondola for the blimp-rl link protocol, version 2 (docs/protocol.md).
//
// An Arduino Uno/Nano-class board on the blimp: an HC-SR04-style ultrasound
// sensor looking down, two thrust motors through ESCs (or H-bridges with PWM),
// and USB serial (or a radio modem on the serial pins) to `blimp fly --link
// serial:///dev/ttyUSB0?baud=115200 --key-file link.key`. A sketch of the
// protocol, not compiled in this repository; the tested reference is
// crates/link/src/session.rs (GondolaSessions) and crates/link/src/server.rs.
//
// Needs rweather's Crypto library (Arduino Library Manager: "Crypto"), for
// SHA256 with its HMAC and for RNG. Put the 32 bytes of your link key (the
// 64 hex digits `blimp keygen` wrote) into LINK_KEY below.
//
// Wiring (change to suit): TRIG 7, ECHO 8, motor ESC signals on 9 and 10,
// battery divider (1:2) on A0, A1 left floating (a noise source for RNG).

#include <Servo.h>
#include <SHA256.h>
#include <RNG.h>

const uint8_t LINK_KEY[32] = {
  // 0x00, 0x01, ... : the link key, 32 bytes. Never leave this at zeros.
  0
};

const uint8_t PIN_TRIG = 7, PIN_ECHO = 8, PIN_MOTOR_A = 9, PIN_MOTOR_B = 10, PIN_BATTERY = A0, PIN_NOISE = A1;
const uint32_t SENSOR_PERIOD_MS = 100;      // 10 readings per second
const uint32_t STATUS_PERIOD_MS = 1000;
const uint32_t FAILSAFE_TIMEOUT_MS = 2000;  // no command for 2 s -> failsafe
const float FAILSAFE_COMMAND = 0.0;         // motors off
const float COMMAND_LIMIT = 0.8;
const uint8_t MAX_LINE = 192;
const uint8_t TAG_BYTES = 16;               // HMAC-SHA-256 truncated to 128 bits
const uint8_t NONCE_BYTES = 16;
const uint8_t MAX_PENDING = 2;              // unconfirmed handshakes kept (RAM is short)

struct Keys { uint8_t toGondola[32]; uint8_t toController[32]; };
struct Pending { Keys keys; uint8_t nc[NONCE_BYTES]; uint8_t ng[NONCE_BYTES]; };

Servo motorA, motorB;
uint32_t seqOut = 0;            // our sequence numbers
bool bound = false;             // a controller session is bound
Keys session;                   // its keys
int32_t newestIn = -1;          // newest sequence number in it
Pending pending[MAX_PENDING];   // handshakes answered, not yet confirmed
uint8_t pendingCount = 0;
uint8_t helloToGondola[32], helloToController[32];
float command = FAILSAFE_COMMAND;
bool failsafe = true;
uint32_t lastCommandMs = 0, lastSensorMs = 0, lastStatusMs = 0;
char line[MAX_LINE];
uint8_t lineLength = 0;
bool overflow = false;

// HMAC-SHA-256 of label || a || b under `key` (a, b may be null).
void hmac(const uint8_t *key, size_t keyLength, const char *label,
          const uint8_t *a, const uint8_t *b, size_t partLength, uint8_t out[32]) {
  SHA256 sha;
  sha.resetHMAC(key, keyLength);
  sha.update(label, strlen(label));
  if (a) sha.update(a, partLength);
  if (b) sha.update(b, partLength);
  sha.finalizeHMAC(key, keyLength, out, 32);
}

void deriveSession(const uint8_t *nc, const uint8_t *ng, Keys &keys) {
  hmac(LINK_KEY, 32, "blimp-rl v2 session to gondola", nc, ng, NONCE_BYTES, keys.toGondola);
  hmac(LINK_KEY, 32, "blimp-rl v2 session to controller", nc, ng, NONCE_BYTES, keys.toController);
}

void tagOf(const uint8_t key[32], const char *body, uint8_t tag[32]) {
  SHA256 sha;
  sha.resetHMAC(key, 32);
  sha.update(body, strlen(body));
  sha.finalizeHMAC(key, 32, tag, 32);
}

// Constant-time comparison of a line's tag (hex) with body's MAC under key.
bool verify(const uint8_t key[32], const char *body, const char *hex) {
  uint8_t tag[32];
  tagOf(key, body, tag);
  uint8_t diff = 0;
  for (uint8_t i = 0; i < TAG_BYTES; i++) {
    char pair[3] = {hex[2 * i], hex[2 * i + 1], 0};
    diff |= tag[i] ^ (uint8_t)strtoul(pair, NULL, 16);
  }
  return diff == 0;
}

// Send "$<body>#<32 hex digits of its MAC under key>\n".
void sendBody(const char *body, const uint8_t key[32]) {
  uint8_t tag[32];
  tagOf(key, body, tag);
  Serial.print('$');
  Serial.print(body);
  Serial.print('#');
  for (uint8_t i = 0; i < TAG_BYTES; i++) {
    if (tag[i] < 16) Serial.print('0');
    Serial.print(tag[i], HEX);  // upper case: the controller reads either
  }
  Serial.print('\n');
}

void toHex(const uint8_t *bytes, uint8_t n, char *out) {
  for (uint8_t i = 0; i < n; i++) sprintf(out + 2 * i, "%02x", bytes[i]);
}

bool fromHex(const char *text, uint8_t *bytes, uint8_t n) {
  if (strlen(text) != 2 * n) return false;
  for (uint8_t i = 0; i < 2 * n; i++) if (!isxdigit(text[i])) return false;
  for (uint8_t i = 0; i < n; i++) {
    char pair[3] = {text[2 * i], text[2 * i + 1], 0};
    bytes[i] = (uint8_t)strtoul(pair, NULL, 16);
  }
  return true;
}

// Arduino's snprintf has no %f: print value * 1000 as an integer with three decimals.
void formatMillis(char *out, size_t size, float value) {
  long m = lround(value * 1000.0);
  const char *sign = m < 0 ? "-" : "";
  if (m < 0) m = -m;
  snprintf(out, size, "%s%ld.%03ld", sign, m / 1000, m % 1000);
}

// Answer a controller hello (helloBytes long) with nonce nc:
// "HI,seq,2,rate,timeout,failsafe,nc,ng". A repeated hello gets the nonce
// it got before (no new handshake); a new one a fresh nonce of ours and a
// pending session. An answer longer than the hello is never sent.
void answerHello(const uint8_t *nc, size_t helloBytes) {
  uint8_t ng[NONCE_BYTES];
  int8_t known = -1;
  for (uint8_t k = 0; k < pendingCount; k++) {
    if (memcmp(pending[k].nc, nc, NONCE_BYTES) == 0) known = k;
  }
  if (known >= 0) {
    memcpy(ng, pending[known].ng, NONCE_BYTES);
  } else {
    if (!RNG.available(NONCE_BYTES)) return;  // not enough entropy yet: it retries
    RNG.rand(ng, NONCE_BYTES);
  }
  char body[160], rate[12], fs[12], ncHex[33], ngHex[33];
  formatMillis(rate, sizeof rate, 1000.0 / SENSOR_PERIOD_MS);
  formatMillis(fs, sizeof fs, FAILSAFE_COMMAND);
  toHex(nc, NONCE_BYTES, ncHex);
  toHex(ng, NONCE_BYTES, ngHex);
  snprintf(body, sizeof body, "HI,%lu,2,%s,%lu,%s,%s,%s", seqOut, rate, FAILSAFE_TIMEOUT_MS, fs, ncHex, ngHex);
  // '$', the body, '#', the MAC's hex digits and '\n'.
  if (strlen(body) + 3 + 2 * TAG_BYTES > helloBytes) return;
  if (known < 0) {
    if (pendingCount == MAX_PENDING) {
      memmove(&pending[0], &pending[1], sizeof(Pending) * (MAX_PENDING - 1));
      pendingCount--;
    }
    Pending &p = pending[pendingCount++];
    memcpy(p.nc, nc, NONCE_BYTES);
    memcpy(p.ng, ng, NONCE_BYTES);
    deriveSession(nc, ng, p.keys);
  }
  seqOut++;
  sendBody(body, helloToController);
}

void applyCommand(float c) {
  if (c > COMMAND_LIMIT) c = COMMAND_LIMIT;
  if (c < -COMMAND_LIMIT) c = -COMMAND_LIMIT;
  // ESC pulse: 1500 us stop, +-400 us for full reverse/forward at |c| = 0.8.
  int pulse = 1500 + (int)(c / COMMAND_LIMIT * 400.0);
  motorA.writeMicroseconds(pulse);
  motorB.writeMicroseconds(pulse);
}

// A command or heartbeat of the bound session (fields after type and seq).
void obey(const char *type, char *rest) {
  if (strcmp(type, "CM") == 0) {
    char *value = strtok(rest, ",");
    if (!value || strtok(NULL, ",")) return;
    command = atof(value);
    lastCommandMs = millis();
    failsafe = false;
  } else if (strcmp(type, "HB") == 0) {
    lastCommandMs = millis();
  }
}

// Handle one received line (without '\n'). Nothing in a line is believed
// before its MAC checks out: a stranger's line changes nothing here.
void handleLine(char *text) {
  if (text[0] != '$') return;
  char *hash = strrchr(text, '#');
  if (!hash || strlen(hash) != 1 + 2 * TAG_BYTES) return;
  *hash = '\0';
  char *body = text + 1, *tag = hash + 1;
  char copy[MAX_LINE];
  strncpy(copy, body, sizeof copy);
  copy[sizeof copy - 1] = '\0';
  char *type = strtok(copy, ",");
  char *seqText = strtok(NULL, ",");
  if (!type || !seqText) return;
  int32_t seq = atol(seqText);
  char *rest = strtok(NULL, "");
  if (bound && verify(session.toGondola, body, tag)) {
    if (seq <= newestIn) return;  // a replay, or late
    newestIn = seq;
    obey(type, rest);
    return;
  }
  for (uint8_t k = 0; k < pendingCount; k++) {
    if (verify(pending[k].keys.toGondola, body, tag)) {
      // The controller's first line in a session we answered: bind to it.
      // Handshakes answered before it are over; a newer one may follow.
      if (strcmp(type, "CM") != 0 && strcmp(type, "HB") != 0) return;
      session = pending[k].keys;
      bound = true;
      memmove(&pending[0], &pending[k + 1], sizeof(Pending) * (pendingCount - k - 1));
      pendingCount -= k + 1;
      newestIn = seq;
      obey(type, rest);
      return;
    }
  }
  if (strcmp(type, "CH") == 0 && verify(helloToGondola, body, tag)) {
    // "CH,seq,2,nc,000...": the padding makes it as long as our answer.
    size_t helloBytes = strlen(body) + 3 + 2 * TAG_BYTES;
    char *version = strtok(rest, ",");
    char *nonceText = strtok(NULL, ",");
    uint8_t nc[NONCE_BYTES];
    if (version && atoi(version) == 2 && nonceText && fromHex(nonceText, nc, NONCE_BYTES)) answerHello(nc, helloBytes);
  }
}

// Distance to the floor in mm, or -1 for no echo (timeout ~ 4 m).
long readRangeMm() {
  digitalWrite(PIN_TRIG, LOW);
  delayMicroseconds(2);
  digitalWrite(PIN_TRIG, HIGH);
  delayMicroseconds(10);
  digitalWrite(PIN_TRIG, LOW);
  unsigned long echoUs = pulseIn(PIN_ECHO, HIGH, 25000UL);
  if (echoUs == 0) return -1;
  return (long)(echoUs * 0.1715);  // speed of sound 343 m/s, there and back
}

void setup() {
  Serial.begin(115200);
  pinMode(PIN_TRIG, OUTPUT);
  pinMode(PIN_ECHO, INPUT);
  motorA.attach(PIN_MOTOR_A);
  motorB.attach(PIN_MOTOR_B);
  applyCommand(FAILSAFE_COMMAND);
  hmac(LINK_KEY, 32, "blimp-rl v2 hello to gondola", NULL, NULL, 0, helloToGondola);
  hmac(LINK_KEY, 32, "blimp-rl v2 hello to controller", NULL, NULL, 0, helloToController);
  // Nonces must never repeat across power cycles: RNG keeps its state in
  // EEPROM and mixes in what it is given.
  RNG.begin("blimp-rl gondola");
}

void loop() {
  uint16_t noise = analogRead(PIN_NOISE) ^ (uint16_t)micros();
  RNG.stir((const uint8_t *)&noise, sizeof noise, 2);
  RNG.loop();
  while (Serial.available()) {
    char c = Serial.read();
    if (c == '\n') {
      if (!overflow) {
        if (lineLength > 0 && line[lineLength - 1] == '\r') lineLength--;
        line[lineLength] = '\0';
        handleLine(line);
      }
      lineLength = 0;
      overflow = false;
    } else if (!overflow) {
      if (lineLength < MAX_LINE - 1) line[lineLength++] = c;
      else overflow = true;  // too long: drop the whole line
    }
  }
  uint32_t now = millis();
  if (now - lastCommandMs > FAILSAFE_TIMEOUT_MS) failsafe = true;
  applyCommand(failsafe ? FAILSAFE_COMMAND : command);
  if (!bound) return;  // readings go to the bound controller only
  if (now - lastSensorMs >= SENSOR_PERIOD_MS) {
    lastSensorMs = now;
    long mm = readRangeMm();
    char body[48];
    if (mm < 0) snprintf(body, sizeof body, "RG,%lu,%lu,NONE", seqOut++, now);
    else snprintf(body, sizeof body, "RG,%lu,%lu,%ld", seqOut++, now, mm);
    sendBody(body, session.toController);
  }
  if (now - lastStatusMs >= STATUS_PERIOD_MS) {
    lastStatusMs = now;
    char body[64], applied[12];
    formatMillis(applied, sizeof applied, failsafe ? FAILSAFE_COMMAND : command);
    unsigned int batteryMv = (unsigned int)(analogRead(PIN_BATTERY) * (5000.0 / 1023.0) * 2.0);
    snprintf(body, sizeof body, "ST,%lu,%lu,%u,%s,%d", seqOut++, now, batteryMv, applied, failsafe ? 1 : 0);
    sendBody(body, session.toController);
  }
}
