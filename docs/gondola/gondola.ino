// Reference gondola for the blimp-rl link protocol, version 1 (docs/protocol.md).
//
// An Arduino Uno/Nano-class board on the blimp: an HC-SR04-style ultrasound
// sensor looking down, two thrust motors through ESCs (or H-bridges with PWM),
// and USB serial (or a radio modem on the serial pins) to `blimp fly --link
// serial:///dev/ttyUSB0?baud=115200`. A sketch of the protocol, not compiled
// in this repository; the tested reference is crates/link/src/server.rs.
//
// Wiring (change to suit): TRIG 7, ECHO 8, motor ESC signals on 9 and 10,
// battery divider (1:2) on A0.

#include <Servo.h>

const uint8_t PIN_TRIG = 7, PIN_ECHO = 8, PIN_MOTOR_A = 9, PIN_MOTOR_B = 10, PIN_BATTERY = A0;
const uint32_t SENSOR_PERIOD_MS = 100;      // 10 readings per second
const uint32_t STATUS_PERIOD_MS = 1000;
const uint32_t FAILSAFE_TIMEOUT_MS = 2000;  // no command for 2 s -> failsafe
const float FAILSAFE_COMMAND = 0.0;         // motors off
const float COMMAND_LIMIT = 0.8;
const uint8_t MAX_LINE = 96;

Servo motorA, motorB;
uint32_t seqOut = 0;                 // our sequence numbers
long newestIn = -1;                  // newest controller sequence number seen
float command = FAILSAFE_COMMAND;
bool failsafe = true;
uint32_t lastCommandMs = 0, lastSensorMs = 0, lastStatusMs = 0;
char line[MAX_LINE];
uint8_t lineLength = 0;
bool overflow = false;

uint8_t checksum(const char *body) {
  uint8_t sum = 0;
  while (*body) sum ^= (uint8_t)*body++;
  return sum;
}

// Send "$<body>*CK\n".
void sendBody(const char *body) {
  char ck[3];
  snprintf(ck, sizeof ck, "%02X", checksum(body));
  Serial.print('$');
  Serial.print(body);
  Serial.print('*');
  Serial.print(ck);
  Serial.print('\n');
}

// Arduino's snprintf has no %f: print value * 1000 as an integer with three decimals.
void formatMillis(char *out, size_t size, float value) {
  long m = lround(value * 1000.0);
  const char *sign = m < 0 ? "-" : "";
  if (m < 0) m = -m;
  snprintf(out, size, "%s%ld.%03ld", sign, m / 1000, m % 1000);
}

void sendHello() {
  char body[64], rate[12], fs[12];
  formatMillis(rate, sizeof rate, 1000.0 / SENSOR_PERIOD_MS);
  formatMillis(fs, sizeof fs, FAILSAFE_COMMAND);
  snprintf(body, sizeof body, "HI,%lu,1,%s,%lu,%s", seqOut++, rate, FAILSAFE_TIMEOUT_MS, fs);
  sendBody(body);
}

void applyCommand(float c) {
  if (c > COMMAND_LIMIT) c = COMMAND_LIMIT;
  if (c < -COMMAND_LIMIT) c = -COMMAND_LIMIT;
  // ESC pulse: 1500 us stop, +-400 us for full reverse/forward at |c| = 0.8.
  int pulse = 1500 + (int)(c / COMMAND_LIMIT * 400.0);
  motorA.writeMicroseconds(pulse);
  motorB.writeMicroseconds(pulse);
}

// Handle one received line (without '\n'); malformed lines are ignored.
void handleLine(char *text) {
  if (text[0] != '$') return;
  char *star = strrchr(text, '*');
  if (!star || strlen(star) != 3) return;
  *star = '\0';
  char *body = text + 1;
  if (strtoul(star + 1, NULL, 16) != checksum(body)) return;
  char *type = strtok(body, ",");
  char *seqText = strtok(NULL, ",");
  if (!type || !seqText) return;
  long seq = atol(seqText);
  bool hello = strcmp(type, "CH") == 0;
  if (hello && seq == 0) newestIn = -1;  // the controller restarted
  if (seq <= newestIn) return;            // duplicate or out of order
  newestIn = seq;
  if (hello) {
    sendHello();
  } else if (strcmp(type, "CM") == 0) {
    char *value = strtok(NULL, ",");
    if (!value || strtok(NULL, ",")) return;
    command = atof(value);
    lastCommandMs = millis();
    failsafe = false;
  } else if (strcmp(type, "HB") == 0) {
    lastCommandMs = millis();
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
  sendHello();
}

void loop() {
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
  if (now - lastSensorMs >= SENSOR_PERIOD_MS) {
    lastSensorMs = now;
    long mm = readRangeMm();
    char body[48];
    if (mm < 0) snprintf(body, sizeof body, "RG,%lu,%lu,NONE", seqOut++, now);
    else snprintf(body, sizeof body, "RG,%lu,%lu,%ld", seqOut++, now, mm);
    sendBody(body);
  }
  if (now - lastStatusMs >= STATUS_PERIOD_MS) {
    lastStatusMs = now;
    char body[64], applied[12];
    formatMillis(applied, sizeof applied, failsafe ? FAILSAFE_COMMAND : command);
    unsigned int batteryMv = (unsigned int)(analogRead(PIN_BATTERY) * (5000.0 / 1023.0) * 2.0);
    snprintf(body, sizeof body, "ST,%lu,%lu,%u,%s,%d", seqOut++, now, batteryMv, applied, failsafe ? 1 : 0);
    sendBody(body);
  }
}
